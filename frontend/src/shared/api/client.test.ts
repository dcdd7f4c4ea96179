import { describe, expect, it } from "vitest";
import { ApiError, messageOf, unwrap } from "./client";

const response = (status: number) => new Response(null, { status });

describe("the service's errors", () => {
  it("shows what the service said, not the status", () => {
    const body = { error: "not_found", message: "no dialog 7", field: null, detail: "no dialog 7" };
    expect(messageOf(body, 404)).toBe("no dialog 7");
    expect(messageOf({ detail: "gone" }, 410)).toBe("gone");
    expect(messageOf(undefined, 502)).toBe("HTTP 502");
  });
  it("unwraps the data, or throws an ApiError with the status and the message", () => {
    expect(unwrap({ data: [1], response: response(200) })).toEqual([1]);
    const failed = () => unwrap({ error: { message: "turn 3 is decided" }, response: response(409) });
    expect(failed).toThrow(ApiError);
    expect(failed).toThrow("turn 3 is decided");
    try {
      failed();
    } catch (e) {
      expect((e as ApiError).status).toBe(409);
    }
  });
});
