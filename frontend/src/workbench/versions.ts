/** Model versions as the workbench names them: always by id ("v3"), the active one marked. */
import type { ModelVersion } from "./reviewApi";

export function versionName(id: number, versions: readonly ModelVersion[]): string {
  return versions.find((v) => v.id === id)?.active ? `v${id} (active)` : `v${id}`;
}

/** "v3 (active) · retrain · 12 dialogs" for a picker's option. */
export function versionOption(v: ModelVersion): string {
  const parts = [v.active ? `v${v.id} (active)` : `v${v.id}`, v.source, `${v.n_dialogs} dialog${v.n_dialogs === 1 ? "" : "s"}`];
  if (!v.has_policy) parts.push("no policy");
  return parts.join(" · ");
}

/** Newest first, as a picker lists them. */
export function newestFirst(versions: readonly ModelVersion[]): ModelVersion[] {
  return [...versions].sort((a, b) => b.id - a.id);
}
