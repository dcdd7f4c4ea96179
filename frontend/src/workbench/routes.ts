/** The workbench's hash routes: #/workbench, #/workbench/dialogs/<id>, #/workbench/dashboard. */
export type WorkbenchRoute = { page: "browse" } | { page: "replay"; dialogId: number } | { page: "dashboard" };

export function isWorkbenchHash(hash: string): boolean {
  return hash === "#/workbench" || hash.startsWith("#/workbench/");
}

export function parseWorkbenchHash(hash: string): WorkbenchRoute {
  const replay = /^#\/workbench\/dialogs\/(\d+)$/.exec(hash);
  if (replay) return { page: "replay", dialogId: Number(replay[1]) };
  if (hash === "#/workbench/dashboard") return { page: "dashboard" };
  return { page: "browse" };
}

export function workbenchHash(route: WorkbenchRoute): string {
  if (route.page === "replay") return `#/workbench/dialogs/${route.dialogId}`;
  if (route.page === "dashboard") return "#/workbench/dashboard";
  return "#/workbench";
}
