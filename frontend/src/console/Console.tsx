import { useCallback, useEffect, useMemo, useReducer, useRef, useState } from "preact/hooks";
import { adaptEvent } from "./adapt";
import { ApiError } from "../shared/api/client";
import type { ConsoleApi, Me } from "./api";
import { LiveStream, type ConnectionState } from "./live";
import { canDecide, dialogReducer, initialDialogState } from "./dialogState";
import { DecisionOutbox, newIdempotencyKey } from "./outbox";
import { assignShortcuts } from "./panelModel";
import type { Belief, DialogSummary, DomainView, Mode, PanelButtonView, UnlabeledTurnView } from "./types";
import { DemoVisitorLauncher, DialogList } from "./DialogList";
import { DialogConsole } from "./DialogConsole";
import { ConnectionBadge } from "./Status";

function dialogFromHash(): string | null {
  const match = /^#\/dialogs\/([^/]+)$/.exec(window.location.hash);
  return match?.[1] ?? null;
}

/** navigator.onLine, following the browser's online/offline events. */
function useBrowserOnline(): boolean {
  const [online, setOnline] = useState(() => navigator.onLine);
  useEffect(() => {
    const up = () => setOnline(true);
    const down = () => setOnline(false);
    window.addEventListener("online", up);
    window.addEventListener("offline", down);
    setOnline(navigator.onLine);
    return () => {
      window.removeEventListener("online", up);
      window.removeEventListener("offline", down);
    };
  }, []);
  return online;
}

/** The wizard's console: the open dialogs, the watched one's panel, live over the event stream. */
export function Console({ api, me, onLogout }: { api: ConsoleApi; me: Me; onLogout: () => void }) {
  const [domain, setDomain] = useState<DomainView | null>(null);
  const [dialogs, setDialogs] = useState<DialogSummary[]>([]);
  const [selected, setSelected] = useState<string | null>(dialogFromHash);
  const [connection, setConnection] = useState<ConnectionState>("connecting");
  const browserOnline = useBrowserOnline();
  // The stream's own state lags a lost network (no error until a read fails): the browser's
  // offline event says it at once.
  const shownConnection: ConnectionState = browserOnline ? connection : "offline";
  const [state, dispatch] = useReducer(dialogReducer, initialDialogState);
  const [queued, setQueued] = useState(0);
  const [notice, setNotice] = useState<string | null>(null);
  const [initialBelief, setInitialBelief] = useState<Belief | null>(null);
  const [queue, setQueue] = useState<UnlabeledTurnView[]>([]);
  const stateRef = useRef(state);
  stateRef.current = state;
  const selectedRef = useRef(selected);
  selectedRef.current = selected;

  const outbox = useMemo(
    () => new DecisionOutbox(window.localStorage, (d) => api.sendDecision(d)),
    [api],
  );

  const loadDialogs = useCallback(() => {
    api.listDialogs().then(setDialogs, () => undefined);
  }, [api]);

  // The "to label" queue of the watched dialog; refreshed a moment after its turns change.
  const queueTimer = useRef<ReturnType<typeof setTimeout> | null>(null);
  const loadQueue = useCallback(() => {
    if (queueTimer.current) return;
    queueTimer.current = setTimeout(() => {
      queueTimer.current = null;
      const id = selectedRef.current;
      if (!id) return setQueue([]);
      api.unlabeledTurns(id).then(
        (items) => selectedRef.current === id && setQueue(items),
        () => undefined,
      );
    }, 150);
  }, [api]);

  const loadSelected = useCallback(() => {
    const id = selectedRef.current;
    if (!id) return;
    loadQueue();
    api.getDialog(id).then(
      (dialog) => {
        if (selectedRef.current !== id) return;
        if (dialog.turn === 1 && !dialog.turns.some((t) => t.observation)) setInitialBelief(dialog.belief);
        dispatch({ type: "loaded", dialog });
      },
      (err: unknown) => setNotice(err instanceof Error ? err.message : String(err)),
    );
  }, [api, loadQueue]);

  useEffect(() => {
    api.domain().then((d) => setDomain(assignShortcuts(d)), (err: unknown) => setNotice(String(err)));
  }, [api]);

  // Outcomes of sent decisions → the clicked button's state; the queue length → the badge.
  useEffect(() => {
    let retry: ReturnType<typeof setTimeout> | null = null;
    setQueued(outbox.pending().length);
    const unsubscribe = outbox.subscribe(({ key, outcome }) => {
      setQueued(outbox.pending().length);
      if (outcome.kind === "accepted") dispatch({ type: "clickAccepted", key, executed: outcome.executed });
      else if (outcome.kind === "offline") {
        dispatch({ type: "clickQueued", key });
        // The stream's reconnect flushes too; this covers a server that answers 503 meanwhile.
        if (!retry) retry = setTimeout(() => ((retry = null), void outbox.flush()), 1000);
      } else {
        dispatch({ type: "clickFailed", key, error: outcome.message });
        setNotice(`Decision not taken: ${outcome.message}`);
        loadSelected();
      }
    });
    return () => {
      unsubscribe();
      if (retry) clearTimeout(retry);
    };
  }, [outbox, loadSelected]);

  useEffect(() => {
    const stream = new LiveStream({
      url: api.eventsUrl(),
      onState: setConnection,
      onOpen: () => {
        // Whatever happened while we were away: reload, then send what was queued.
        loadDialogs();
        loadSelected();
        void outbox.flush();
      },
      onEvent: (raw) => {
        const event = adaptEvent(raw);
        if (!event) return;
        if (event.type === "dialog.opened" || event.type === "dialog.ended" || event.type === "dialog.stale") loadDialogs();
        else if ("dialogId" in event && "turn" in event) {
          const heard = event.type === "observation";
          setDialogs((list) =>
            list.map((d) =>
              d.id === event.dialogId
                ? { ...d, turn: Math.max(d.turn, event.turn + (heard ? 1 : 0)), stale: heard ? false : d.stale }
                : d,
            ),
          );
        }
        if ("dialogId" in event && event.dialogId === selectedRef.current) {
          if (event.type === "decision" || event.type === "label") loadQueue();
          if (event.type === "dialog.stale") loadSelected();
        }
        if (event.type === "mode") setDialogs((list) => list.map((d) => (d.id === event.dialogId ? { ...d, mode: event.mode } : d)));
        dispatch({ type: "event", event });
      },
    });
    stream.start();
    return () => stream.stop();
  }, [api, outbox, loadDialogs, loadSelected, loadQueue]);

  useEffect(() => {
    const onHash = () => setSelected(dialogFromHash());
    window.addEventListener("hashchange", onHash);
    return () => window.removeEventListener("hashchange", onHash);
  }, []);

  useEffect(() => {
    setNotice(null);
    setInitialBelief(null);
    setQueue([]);
    if (selected) loadSelected();
    else dispatch({ type: "closed" });
  }, [selected, loadSelected]);

  const select = useCallback((id: string) => {
    window.location.hash = `#/dialogs/${id}`;
    setSelected(id);
  }, []);

  /** The click: optimistic state first (rendered in this frame), then the outbox sends it. */
  const decide = useCallback(
    (button: PanelButtonView) => {
      const current = stateRef.current;
      const dialog = current.dialog;
      if (!dialog || !canDecide(current)) return;
      const key = newIdempotencyKey();
      dispatch({
        type: "clicked",
        click: { key, turn: dialog.turn, action: button.act, speechAct: button.id, suggested: dialog.suggestion?.action ?? null },
      });
      // Picking the suggested act is an explicit accept (in supervised mode: the confirmation).
      const accept = button.act === dialog.suggestion?.action;
      outbox.submit({ dialogId: dialog.id, turn: dialog.turn, action: button.act, speechAct: button.id, reason: null, accept }, key);
      setQueued(outbox.pending().length);
    },
    [outbox],
  );

  const giveReason = useCallback(
    (reason: string) => {
      const current = stateRef.current;
      const override = current.override;
      const dialog = current.dialog;
      if (!override || !dialog) return;
      dispatch({ type: "reasonGiven", turn: override.turn, reason });
      api.labelTurn(dialog.id, override.turn, override.action, reason).then(
        () => loadSelected(),
        (err: unknown) => setNotice(`Reason not stored: ${err instanceof ApiError ? err.message : String(err)}`),
      );
    },
    [api, loadSelected],
  );

  const changeMode = useCallback(
    (mode: Mode, beta: number | null) => {
      const dialog = stateRef.current.dialog;
      if (!dialog) return;
      api.setMode(dialog.id, mode, beta).then(
        () => loadSelected(),
        (err: unknown) => setNotice(`Mode not changed: ${err instanceof Error ? err.message : String(err)}`),
      );
    },
    [api, loadSelected],
  );

  const hold = useCallback(
    (turn: number) => {
      const dialog = stateRef.current.dialog;
      if (!dialog) return;
      api.holdProposal(dialog.id, turn).then(
        (pending) => pending && dispatch({ type: "event", event: { type: "proposal", dialogId: dialog.id, turn, pending } }),
        (err: unknown) => setNotice(`Not held: ${err instanceof Error ? err.message : String(err)}`),
      );
    },
    [api],
  );

  const labelQueued = useCallback(
    (item: UnlabeledTurnView, action: string) => {
      // Optimistic: the item leaves the queue at once; a failure brings it back.
      setQueue((items) => items.filter((i) => !(i.dialogId === item.dialogId && i.turn === item.turn)));
      const reason = action === item.action ? null : "label queue: not the policy's act";
      api.labelTurn(item.dialogId, item.turn, action, reason).then(
        () => loadQueue(),
        (err: unknown) => {
          setNotice(`Label not stored: ${err instanceof Error ? err.message : String(err)}`);
          loadQueue();
        },
      );
    },
    [api, loadQueue],
  );

  const endDialog = useCallback(
    (id: string, reason: string) => {
      api.endDialog(id, reason).then(
        () => {
          loadDialogs();
          if (selectedRef.current === id) loadSelected();
        },
        (err: unknown) => setNotice(`Dialog not ended: ${err instanceof Error ? err.message : String(err)}`),
      );
    },
    [api, loadDialogs, loadSelected],
  );

  const stopDemo = useCallback(() => {
    const id = selectedRef.current;
    if (!id) return;
    api.stopDemoOf(id).then(
      () => endDialog(id, "demo_stopped"),
      (err: unknown) => setNotice(`Demo not stopped: ${err instanceof Error ? err.message : String(err)}`),
    );
  }, [api, endDialog]);

  return (
    <div class="app">
      <header class="app-header" data-native-keys>
        <h1>ozmimic</h1>
        <ConnectionBadge state={connection} browserOnline={browserOnline} queued={queued} />
        <a href="#/workbench" class="workbench-link">
          Workbench
        </a>
        <span class="me">
          {me.name} ({me.role})
        </span>
        <button type="button" class="logout" onClick={onLogout}>
          Log out
        </button>
      </header>
      <aside class="sidebar">
        <DialogList
          dialogs={dialogs}
          selected={selected}
          onSelect={select}
          onCloseStale={me.role === "wizard" || me.role === "admin" ? (id) => endDialog(id, "stale") : null}
        />
        <DemoVisitorLauncher
          api={api}
          onStarted={(visitor) => {
            loadDialogs();
            select(visitor.dialogId);
          }}
        />
      </aside>
      {domain ? (
        <DialogConsole
          domain={domain}
          state={state}
          connection={shownConnection}
          initialBelief={initialBelief}
          notice={notice}
          canAct={me.role === "wizard" || me.role === "admin"}
          onDecide={decide}
          onReason={giveReason}
          onMode={changeMode}
          onHold={hold}
          queue={queue}
          onLabelQueued={labelQueued}
          onEnd={(reason) => selected && endDialog(selected, reason)}
          onStopDemo={stopDemo}
        />
      ) : (
        <main class="console empty">Loading the domain…</main>
      )}
    </div>
  );
}
