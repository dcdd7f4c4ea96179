/**
 * The dialog browser's filters and page as plain data, and their two encodings: the URL
 * (what a reload, the back button and a bookmark keep) and the review API's query.
 */
import type { BrowseQuery } from "./reviewApi";
import type { WorkbenchQuery } from "./routes";

export const PAGE_SIZE = 50;

export interface Filters {
  robot: string;
  mode: string;
  status: string;
  tag: string;
  userType: string;
  version: string;
  from: string;
  to: string;
  unlabeled: boolean;
  excluded: string;
}

export const EMPTY_FILTERS: Filters = {
  robot: "",
  mode: "",
  status: "",
  tag: "",
  userType: "",
  version: "",
  from: "",
  to: "",
  unlabeled: false,
  excluded: "",
};

/** Filters and the keyset trail: the cursor of every page after the first, oldest last. */
export interface BrowseState {
  filters: Filters;
  trail: number[];
}

const URL_KEYS: Record<Exclude<keyof Filters, "unlabeled">, string> = {
  robot: "robot",
  mode: "mode",
  status: "status",
  tag: "tag",
  userType: "user_type",
  version: "model_version",
  from: "from",
  to: "to",
  excluded: "excluded",
};

export function browseStateFromQuery(query: WorkbenchQuery): BrowseState {
  const filters: Filters = { ...EMPTY_FILTERS };
  for (const [field, key] of Object.entries(URL_KEYS) as [keyof typeof URL_KEYS, string][]) {
    filters[field] = query[key] ?? "";
  }
  filters.unlabeled = query["unlabeled"] === "1";
  const trail = (query["cursor"] ?? "")
    .split(",")
    .map(Number)
    .filter((n) => Number.isInteger(n) && n > 0);
  return { filters, trail };
}

export function queryOfBrowseState({ filters, trail }: BrowseState): WorkbenchQuery {
  const query: WorkbenchQuery = {};
  for (const [field, key] of Object.entries(URL_KEYS) as [keyof typeof URL_KEYS, string][]) {
    const value = filters[field].trim();
    if (value) query[key] = value;
  }
  if (filters.unlabeled) query["unlabeled"] = "1";
  if (trail.length) query["cursor"] = trail.join(",");
  return query;
}

export function apiQuery({ filters: f, trail }: BrowseState): BrowseQuery {
  const q: BrowseQuery = { limit: PAGE_SIZE };
  if (f.robot) q.robot = f.robot;
  if (f.mode) q.mode = f.mode as BrowseQuery["mode"];
  if (f.status) q.status = f.status as BrowseQuery["status"];
  if (f.tag) q.tag = f.tag;
  if (f.userType) q.user_type = f.userType;
  if (f.version) q.model_version = Number(f.version);
  if (f.from) q.created_from = new Date(f.from).toISOString();
  if (f.to) q.created_to = new Date(f.to).toISOString();
  if (f.unlabeled) q.unlabeled = true;
  if (f.excluded) q.excluded = f.excluded === "yes";
  const cursor = trail[trail.length - 1];
  if (cursor !== undefined) q.cursor = cursor;
  return q;
}

/**
 * "Dialogs 51–100 of more than 100" / "Dialogs 101–112 of 112": the service pages by keyset
 * and counts nothing, but every page before the last one is full, so the last page knows the
 * total.
 */
export function resultCount(page: number, rows: number, more: boolean): string {
  if (rows === 0) return page === 1 ? "No dialog matches." : "No more dialogs on this page.";
  const first = (page - 1) * PAGE_SIZE + 1;
  const last = first + rows - 1;
  if (more) return `Dialogs ${first}–${last} of more than ${last} (page ${page})`;
  const total = `${last} dialog${last === 1 ? "" : "s"} match${last === 1 ? "es" : ""}`;
  return page === 1 ? total : `Dialogs ${first}–${last} of ${last} (page ${page}) · ${total}`;
}
