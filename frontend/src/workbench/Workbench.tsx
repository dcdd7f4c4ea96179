import { useEffect, useState } from "preact/hooks";
import type { ReviewApi } from "./reviewApi";
import { Dashboard } from "./Dashboard";
import { DialogBrowser } from "./DialogBrowser";
import { ReplayPage } from "./ReplayPage";
import { parseWorkbenchHash, workbenchHash, type WorkbenchRoute } from "./routes";
import "./workbench.css";

/** The research workbench: browse and replay recorded dialogs, annotate, evaluate, export. */
export function Workbench({ client, user, onLogout }: { client: ReviewApi; user: { name: string; role: string }; onLogout: () => void }) {
  const [route, setRoute] = useState<WorkbenchRoute>(() => parseWorkbenchHash(window.location.hash));

  // "Dialogs" leads back to the list as last filtered (the replay's way back, too).
  const [browseHash, setBrowseHash] = useState("#/workbench");
  useEffect(() => {
    if (route.page === "browse") setBrowseHash(workbenchHash(route));
  }, [route]);

  useEffect(() => {
    const onHash = () => setRoute(parseWorkbenchHash(window.location.hash));
    window.addEventListener("hashchange", onHash);
    return () => window.removeEventListener("hashchange", onHash);
  }, []);

  return (
    <div class="workbench">
      <header class="app-header">
        <h1>ozmimic workbench</h1>
        <nav class="wb-nav">
          <a href={browseHash} class={route.page === "browse" ? "active" : ""}>
            Dialogs
          </a>
          <a href="#/workbench/dashboard" class={route.page === "dashboard" ? "active" : ""}>
            Dashboard
          </a>
          <a href="#/">Console</a>
        </nav>
        <span class="me">
          {user.name} ({user.role})
        </span>
        <button type="button" class="logout" onClick={onLogout}>
          Log out
        </button>
      </header>
      <main class="wb-main">
        {route.page === "browse" && <DialogBrowser client={client} query={route.query} />}
        {route.page === "replay" && <ReplayPage client={client} dialogId={route.dialogId} />}
        {route.page === "dashboard" && <Dashboard client={client} />}
      </main>
    </div>
  );
}
