import { useState } from "preact/hooks";
import { DEMO_USER_LABELS, DEMO_USER_TYPES, type ConsoleApi, type DemoUserType, type DemoVisitor } from "./api";
import type { DialogSummary } from "./types";

/** Robots and their open dialogs, live; several consoles may each watch another one. */
export function DialogList({
  dialogs,
  selected,
  onSelect,
  onCloseStale = null,
}: {
  dialogs: DialogSummary[];
  selected: string | null;
  onSelect: (id: string) => void;
  /** End a stale dialog (reason "stale"); null for people who may not. */
  onCloseStale?: ((id: string) => void) | null;
}) {
  const byRobot = new Map<string, DialogSummary[]>();
  for (const d of dialogs) byRobot.set(d.robot, [...(byRobot.get(d.robot) ?? []), d]);
  return (
    <nav class="dialog-list" aria-label="Robots and open dialogs">
      <h2>Robots</h2>
      {byRobot.size === 0 && <p class="muted">No open dialogs. Start a robot, or a demo visitor below.</p>}
      <ul>
        {[...byRobot.entries()].map(([robot, list]) => (
          <li key={robot}>
            <div class="robot-name">{robot}</div>
            <ul>
              {list.map((d) => (
                <li key={d.id} data-stale={d.stale ? "" : undefined}>
                  <a
                    href={`#/dialogs/${d.id}`}
                    class={d.id === selected ? "dialog-link selected" : "dialog-link"}
                    aria-current={d.id === selected ? "page" : undefined}
                    data-dialog={d.id}
                    onClick={(e) => {
                      e.preventDefault();
                      onSelect(d.id);
                    }}
                  >
                    dialog {d.id} · {d.mode} · turn {d.turn}
                  </a>
                  {d.stale && (
                    <>
                      <span class="stale-badge" title="Its robot has been silent for a long time">
                        stale
                      </span>
                      {onCloseStale && (
                        <button type="button" class="close-stale link" data-close={d.id} onClick={() => onCloseStale(d.id)}>
                          close
                        </button>
                      )}
                    </>
                  )}
                </li>
              ))}
            </ul>
          </li>
        ))}
      </ul>
    </nav>
  );
}

/** Start a simulated visitor on a simulated robot, so the whole loop runs with no hardware. */
export function DemoVisitorLauncher({ api, onStarted }: { api: ConsoleApi; onStarted: (v: DemoVisitor) => void }) {
  const [userType, setUserType] = useState<DemoUserType>("interested");
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  return (
    <section class="demo" aria-label="Demo visitor">
      <h2>Demo</h2>
      <label>
        visitor
        <select value={userType} onChange={(e) => setUserType((e.target as HTMLSelectElement).value as DemoUserType)}>
          {DEMO_USER_TYPES.map((t) => (
            <option key={t} value={t}>
              {DEMO_USER_LABELS[t]}
            </option>
          ))}
        </select>
      </label>
      <button
        type="button"
        disabled={busy}
        onClick={async () => {
          setBusy(true);
          setError(null);
          try {
            onStarted(await api.startDemoVisitor(userType));
          } catch (err) {
            setError(err instanceof Error ? err.message : String(err));
          } finally {
            setBusy(false);
          }
        }}
      >
        Start demo visitor
      </button>
      {error && (
        <p class="error" role="alert">
          {error}
        </p>
      )}
    </section>
  );
}
