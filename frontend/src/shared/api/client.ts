/**
 * The frontend's one HTTP client, for the console and the workbench alike: openapi-fetch
 * typed by the generated schema, the session cookie, and the CSRF header every
 * state-changing cookie request needs (double submit: read from its cookie). One error type
 * (`ApiError`) and one reading of the service's error bodies (`messageOf`).
 */
import createClient, { type Client, type Middleware } from "openapi-fetch";
import type { paths } from "./schema";

const CSRF_COOKIE = "ozmimic_csrf";
const CSRF_HEADER = "X-CSRF-Token";

function readCookie(name: string): string | null {
  const prefix = `${name}=`;
  for (const part of document.cookie.split(";")) {
    const item = part.trim();
    if (item.startsWith(prefix)) return decodeURIComponent(item.slice(prefix.length));
  }
  return null;
}

/** Double-submit CSRF header on state-changing cookie requests. */
export const csrf: Middleware = {
  onRequest({ request }) {
    if (request.method !== "GET" && request.method !== "HEAD") {
      const token = readCookie(CSRF_COOKIE);
      if (token) request.headers.set(CSRF_HEADER, token);
    }
    return request;
  },
};

/** The typed client, and the base URL it was made with (for links and the event stream). */
export interface ApiClient extends Client<paths> {
  readonly baseUrl: string;
}

export function createApiClient(baseUrl = ""): ApiClient {
  const client = createClient<paths>({ baseUrl, credentials: "same-origin" });
  client.use(csrf);
  return Object.assign(client, { baseUrl });
}

/** A request the service refused (or could not answer): its HTTP status and what it said. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    message: string,
  ) {
    super(message);
  }
}

/** The service's error bodies name the problem; show that, not a status code. */
export function messageOf(error: unknown, status: number): string {
  const body = error as { detail?: unknown; message?: unknown; error?: { message?: unknown } } | undefined;
  const text = body?.error?.message ?? body?.message ?? body?.detail;
  if (typeof text === "string") return text;
  if (text !== undefined) return JSON.stringify(text);
  return `HTTP ${status}`;
}

/** Throws the ApiError of a failed openapi-fetch result. */
export function fail(error: unknown, response: Response): never {
  throw new ApiError(response.status, messageOf(error, response.status));
}

/** Unwraps an openapi-fetch result: the data, or an ApiError carrying the service's message. */
export function unwrap<T>(result: { data?: T; error?: unknown; response: Response }): T {
  if (result.data === undefined) fail(result.error, result.response);
  return result.data;
}
