import { useCallback, useEffect, useState } from "preact/hooks";
import type { BrowseQuery, DialogRow, ReviewClient } from "./client";

type Filters = { robot: string; mode: string; status: string; tag: string; userType: string; version: string; from: string; to: string; unlabeled: boolean; excluded: string };
const EMPTY: Filters = { robot: "", mode: "", status: "", tag: "", userType: "", version: "", from: "", to: "", unlabeled: false, excluded: "" };

function toQuery(f: Filters): BrowseQuery {
  const q: BrowseQuery = { limit: 50 };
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
  return q;
}

/** Every recorded dialog, newest first, filtered; keyset pages ("Older" follows the cursor). */
export function DialogBrowser({ client }: { client: ReviewClient }) {
  const [filters, setFilters] = useState<Filters>(EMPTY);
  const [applied, setApplied] = useState<Filters>(EMPTY);
  const [cursors, setCursors] = useState<(number | null)[]>([null]);
  const [rows, setRows] = useState<DialogRow[]>([]);
  const [next, setNext] = useState<number | null>(null);
  const [tags, setTags] = useState<string[]>([]);
  const [error, setError] = useState<string | null>(null);
  const cursor = cursors[cursors.length - 1] ?? null;

  useEffect(() => {
    client.tags().then(setTags, () => undefined);
  }, [client]);

  useEffect(() => {
    const query = toQuery(applied);
    if (cursor !== null) query.cursor = cursor;
    client.browse(query).then(
      (page) => {
        setRows(page.items);
        setNext(page.next_cursor ?? null);
        setError(null);
      },
      (e: unknown) => setError(String(e)),
    );
  }, [client, applied, cursor]);

  const field = useCallback(
    (name: keyof Filters) => (e: Event) => {
      const target = e.currentTarget as HTMLInputElement;
      setFilters((f) => ({ ...f, [name]: target.type === "checkbox" ? target.checked : target.value }));
    },
    [],
  );

  return (
    <section class="wb-browser">
      <form
        class="wb-filters"
        onSubmit={(e) => {
          e.preventDefault();
          setApplied(filters);
          setCursors([null]);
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
            {tags.map((t) => (
              <option key={t}>{t}</option>
            ))}
          </select>
        </label>
        <label>User type <input value={filters.userType} onInput={field("userType")} size={10} /></label>
        <label>Model version <input value={filters.version} onInput={field("version")} size={4} inputMode="numeric" /></label>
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
      </form>
      {error && <p class="notice">{error}</p>}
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
              <td>{r.model_version_id ?? "–"}</td>
              <td>{r.user_type ?? ""}</td>
              <td>{r.tags.join(", ")}</td>
              <td>{new Date(r.created_at).toLocaleString()}</td>
            </tr>
          ))}
        </tbody>
      </table>
      {rows.length === 0 && !error && <p class="muted">No dialog matches.</p>}
      <div class="wb-pager">
        <button type="button" disabled={cursors.length === 1} onClick={() => setCursors((c) => c.slice(0, -1))}>
          ← Newer
        </button>
        <button type="button" disabled={next === null} onClick={() => setCursors((c) => [...c, next])}>
          Older →
        </button>
      </div>
    </section>
  );
}
