/**
 * The workbench's hash routes: #/workbench[?filters], #/workbench/dialogs/<id>,
 * #/workbench/dashboard. The browser's filters and page live in the query part, so a
 * reload, the back button and a bookmark all keep them.
 */
export type WorkbenchQuery = Record<string, string>;
export type WorkbenchRoute =
  | { page: "browse"; query: WorkbenchQuery }
  | { page: "replay"; dialogId: number }
  | { page: "dashboard" };

function split(hash: string): { path: string; query: WorkbenchQuery } {
  const at = hash.indexOf("?");
  if (at < 0) return { path: hash, query: {} };
  const query: WorkbenchQuery = {};
  for (const [k, v] of new URLSearchParams(hash.slice(at + 1))) if (v !== "") query[k] = v;
  return { path: hash.slice(0, at), query };
}

export function isWorkbenchHash(hash: string): boolean {
  const { path } = split(hash);
  return path === "#/workbench" || path.startsWith("#/workbench/");
}

export function parseWorkbenchHash(hash: string): WorkbenchRoute {
  const { path, query } = split(hash);
  const replay = /^#\/workbench\/dialogs\/(\d+)$/.exec(path);
  if (replay) return { page: "replay", dialogId: Number(replay[1]) };
  if (path === "#/workbench/dashboard") return { page: "dashboard" };
  return { page: "browse", query: path === "#/workbench" ? query : {} };
}

export function workbenchHash(route: WorkbenchRoute): string {
  if (route.page === "replay") return `#/workbench/dialogs/${route.dialogId}`;
  if (route.page === "dashboard") return "#/workbench/dashboard";
  const entries = Object.entries(route.query).filter(([, v]) => v !== "");
  entries.sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0));
  return entries.length ? `#/workbench?${new URLSearchParams(entries).toString()}` : "#/workbench";
}
