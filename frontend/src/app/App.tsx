import { useEffect, useState } from "preact/hooks";
import { Console } from "../console/Console";
import type { ConsoleApi, Me } from "../console/api";
import { isWorkbenchHash } from "../workbench/routes";
import type { ReviewApi } from "../workbench/reviewApi";
import { Workbench } from "../workbench/Workbench";
import { LoginForm } from "./LoginForm";

/** Log in, then the console or the workbench. */
export function App({ api, review }: { api: ConsoleApi; review: ReviewApi }) {
  const [me, setMe] = useState<Me | null | undefined>(undefined);
  useEffect(() => {
    api.me().then(setMe, () => setMe(null));
  }, [api]);
  if (me === undefined) return <p class="loading">Loading…</p>;
  if (me === null) return <LoginForm api={api} onLogin={setMe} />;
  const logout = () => api.logout().finally(() => setMe(null));
  return <Routed api={api} review={review} me={me} onLogout={logout} />;
}

/** The researcher's workbench lives under #/workbench; everything else is the console. */
function Routed({ api, review, me, onLogout }: { api: ConsoleApi; review: ReviewApi; me: Me; onLogout: () => void }) {
  const [workbench, setWorkbench] = useState(() => isWorkbenchHash(window.location.hash));
  useEffect(() => {
    const onHash = () => setWorkbench(isWorkbenchHash(window.location.hash));
    window.addEventListener("hashchange", onHash);
    return () => window.removeEventListener("hashchange", onHash);
  }, []);
  if (workbench) return <Workbench client={review} user={me} onLogout={onLogout} />;
  return <Console api={api} me={me} onLogout={onLogout} />;
}
