import { useCallback, useEffect, useMemo, useState } from "preact/hooks";
import type { DialogRow, ModelVersion, ReviewApi } from "./reviewApi";
import { EMPTY_FILTERS, apiQuery, browseStateFromQuery, queryOfBrowseState, resultCount, type BrowseState, type Filters } from "./filters";
import { workbenchHash, type WorkbenchQuery } from "./routes";
import { VersionPicker } from "./VersionPicker";
import { versionName } from "./versions";

/** Every recorded dialog, newest first, filtered; keyset pages ("Older" follows the cursor);
 * filters and page in the URL. */
export function DialogBrowser({ client, query }: { client: ReviewApi; query: WorkbenchQuery }) {
  // The URL is the one source of the applied filters and the page; the form is a draft.
  const queryKey = JSON.stringify(query);
  const applied = useMemo(() => browseStateFromQuery(query), [queryKey]);
  const [filters, setFilters] = useState<Filters>(applied.filters);
  const [rows, setRows] = useState<DialogRow[]>([]);
  const [next, setNext] = useState<number | null>(null);
  const [loading, setLoading] = useState(true);
  const [tags, setTags] = useState<string[]>([]);
  const [versions, setVersions] = useState<ModelVersion[]>([]);
  const [error, setError] = useState<string | null>(null);
  const [reloads, setReloads] = useState(0);

  useEffect(() => {
    client.tags().then(setTags, () => undefined);
    client.versions().then(setVersions, () => undefined);
  }, [client]);

  useEffect(() => setFilters(applied.filters), [applied]);

  useEffect(() => {
    let current = true;
    setLoading(true);
    client.browse(apiQuery(applied)).then(
      (page) => {
        if (!current) return;
        setRows(page.items);
        setNext(page.next_cursor ?? null);
        setError(null);
        setLoading(false);
      },
      (e: unknown) => {
        if (!current) return;
        // The old rows answered other filters: showing them under the new ones would lie.
        setRows([]);
        setNext(null);
        setError(e instanceof Error ? e.message : String(e));
        setLoading(false);
      },
    );
    return () => {
      current = false;
    };
  }, [client, applied, reloads]);

  const go = (state: BrowseState) => {
    const hash = workbenchHash({ page: "browse", query: queryOfBrowseState(state) });
    // The same filters again: no new history entry, but fresh rows.
    if (hash === window.location.hash) setReloads((n) => n + 1);
    else window.location.hash = hash;
  };

  const field = useCallback(
    (name: keyof Filters) => (e: Event) => {
      const target = e.currentTarget as HTMLInputElement;
      setFilters((f) => ({ ...f, [name]: target.type === "checkbox" ? target.checked : target.value }));
    },
    [],
  );

  const page = applied.trail.length + 1;
  return (
    <section class="wb-browser">
      <form
        class="wb-filters"
        onSubmit={(e) => {
          e.preventDefault();
          go({ filters, trail: [] });
        }}
      >
        <label>Robot <input value={filters.robot} onInput={field("robot")} /></label>
        <label>
          Mode
          <select value={filters.mode} onChange={field("mode")}>
            <option value="">any</option>
            <option>wizard</option>
            <option>dagger</option>
            <option>autonomous</option>
          </select>
        </label>
        <label>
          Status
          <select value={filters.status} onChange={field("status")}>
            <option value="">any</option>
            <option>open</option>
            <option>ended</option>
          </select>
        </label>
        <label>
          Tag
          <select value={filters.tag} onChange={field("tag")}>
            <option value="">any</option>
            {filters.tag && !tags.includes(filters.tag) && <option>{filters.tag}</option>}
            {tags.map((t) => (
              <option key={t}>{t}</option>
            ))}
          </select>
        </label>
        <label>User type <input value={filters.userType} onInput={field("userType")} size={10} /></label>
        <label>
          Model version
          <VersionPicker versions={versions} value={filters.version} any="any" testId="version-filter" onChange={(version) => setFilters((f) => ({ ...f, version }))} />
        </label>
        <label>From <input type="date" value={filters.from} onInput={field("from")} /></label>
        <label>To <input type="date" value={filters.to} onInput={field("to")} /></label>
        <label>
          Excluded
          <select value={filters.excluded} onChange={field("excluded")}>
            <option value="">any</option>
            <option value="yes">yes</option>
            <option value="no">no</option>
          </select>
        </label>
        <label class="check"><input type="checkbox" checked={filters.unlabeled} onChange={field("unlabeled")} /> has unlabeled turns</label>
        <button type="submit">Apply</button>
        <button type="button" onClick={() => go({ filters: EMPTY_FILTERS, trail: [] })}>
          Clear
        </button>
      </form>
      {error && (
        <p class="notice" role="alert">
          Filter not applied: {error}
        </p>
      )}
      {!error && (
        <p class="wb-count muted" data-testid="result-count" aria-live="polite">
          {loading ? "Loading…" : resultCount(page, rows.length, next !== null)}
        </p>
      )}
      <table class="wb-table wb-dialogs">
        <thead>
          <tr>
            <th>dialog</th><th>robot</th><th>mode</th><th>status</th><th>turns</th><th>unlabeled</th><th>model</th><th>user type</th><th>tags</th><th>created</th>
          </tr>
        </thead>
        <tbody>
          {rows.map((r) => (
            <tr key={r.id} data-dialog={r.id} class={r.excluded ? "excluded" : ""}>
              <td><a href={`#/workbench/dialogs/${r.id}`}>#{r.id}</a></td>
              <td>{r.robot}</td>
              <td>{r.mode}</td>
              <td>{r.status}</td>
              <td>{r.turns}</td>
              <td>{r.unlabeled_turns || ""}</td>
              <td>{r.model_version_id === null || r.model_version_id === undefined ? "–" : versionName(r.model_version_id, versions)}</td>
              <td>{r.user_type ?? ""}</td>
              <td>{r.tags.join(", ")}</td>
              <td>{new Date(r.created_at).toLocaleString()}</td>
            </tr>
          ))}
        </tbody>
      </table>
      <div class="wb-pager">
        <button type="button" disabled={page === 1} onClick={() => go({ filters: applied.filters, trail: applied.trail.slice(0, -1) })}>
          ← Newer
        </button>
        <button type="button" disabled={next === null} onClick={() => next !== null && go({ filters: applied.filters, trail: [...applied.trail, next] })}>
          Older →
        </button>
      </div>
    </section>
  );
}
