import { useCallback, useEffect, useMemo, useRef, useState } from "preact/hooks";
import type { ConnectionState } from "./live";
import { currentPending } from "./supervisionModel";
import { canDecide, currentTurn, type DialogConsoleState } from "./dialogState";
import { commandForKey, keyTargetOf } from "./keys";
import { defaultButton, saidSentences, shortcutMap } from "./panelModel";
import type { Belief, DomainView, Mode, PanelButtonView, UnlabeledTurnView } from "./types";
import { LabelQueue } from "./LabelQueue";
import { ServerCountdown } from "./Supervision";
import { KeyMap } from "./KeyMap";
import { BeliefBars } from "./BeliefBars";
import { BeliefTrajectory } from "./BeliefTrajectory";
import { ModeSwitch } from "./ModeSwitch";
import { OverridePrompt } from "./OverridePrompt";
import { Panel } from "./Panel";
import { EnterHint, Heard, SuggestionBox } from "./Status";
import { Timeline } from "./Timeline";

export interface DialogConsoleProps {
  domain: DomainView;
  state: DialogConsoleState;
  connection: ConnectionState;
  initialBelief: Belief | null;
  notice: string | null;
  /** Only wizards (and admins) decide; a researcher's console watches. */
  canAct: boolean;
  onDecide: (button: PanelButtonView) => void;
  /** supervised: stop the server's clock of this turn's proposal. */
  onHold: (turn: number) => void;
  onReason: (reason: string) => void;
  onMode: (mode: Mode, beta: number | null) => void;
  /** Policy turns of this dialog nobody has labelled yet. */
  queue: UnlabeledTurnView[];
  onLabelQueued: (item: UnlabeledTurnView, action: string) => void;
  onEnd: (reason: string) => void;
  onStopDemo: () => void;
}

/** Everything about the watched dialog: status, suggestion, panel, belief, timeline. */
export function DialogConsole({
  domain,
  state,
  connection,
  initialBelief,
  notice,
  canAct,
  onDecide,
  onReason,
  onMode,
  onHold,
  queue,
  onLabelQueued,
  onEnd,
  onStopDemo,
}: DialogConsoleProps) {
  const dialog = state.dialog;
  const keys = useMemo(() => shortcutMap(domain), [domain]);
  const pending = currentPending(dialog);
  // Sentences said in this dialog are marked; Enter sends an unsaid one.
  const said = useMemo(() => saidSentences(dialog?.turns ?? []), [dialog?.turns]);
  const saidRef = useRef(said);
  saidRef.current = said;
  const firstButtonOf = useCallback((act: string) => defaultButton(domain.panel, act, saidRef.current), [domain]);

  const [keysShown, setKeysShown] = useState(false);
  const keysShownRef = useRef(keysShown);
  keysShownRef.current = keysShown;
  const panelRef = useRef<HTMLElement>(null);
  const queueRef = useRef<HTMLElement>(null);
  const queueRefItems = useRef(queue);
  queueRefItems.current = queue;
  const stateRef = useRef(state);
  stateRef.current = state;
  useEffect(() => {
    const onKey = (e: KeyboardEvent) => {
      const command = commandForKey(keys, {
        key: e.key,
        ctrlKey: e.ctrlKey,
        metaKey: e.metaKey,
        altKey: e.altKey,
        repeat: e.repeat,
        target: keyTargetOf(e.target),
        keysShown: keysShownRef.current,
      });
      if (!command) return;
      const current = stateRef.current.dialog;
      // A focused item of the "to label" queue takes Enter (agree) and the acts' keys.
      const focusedItem = (e.target as HTMLElement | null)?.closest?.("[data-queue-item]");
      if (focusedItem && canAct && (command.kind === "accept" || command.kind === "button")) {
        e.preventDefault();
        const id = focusedItem.getAttribute("data-queue-item");
        const items = queueRefItems.current;
        const index = items.findIndex((i) => `${i.dialogId}:${i.turn}` === id);
        const item = items[index];
        if (!item) return;
        onLabelQueued(item, command.kind === "accept" ? item.action : command.button.act);
        // The next item (or the panel, once the queue is empty) takes the focus.
        const next = items[index + 1] ?? items[index - 1];
        const nextEl = next && queueRef.current?.querySelector<HTMLElement>(`[data-queue-item="${next.dialogId}:${next.turn}"]`);
        if (nextEl) nextEl.focus({ preventScroll: true });
        else panelRef.current?.focus({ preventScroll: true });
        return;
      }
      switch (command.kind) {
        case "showKeys":
        case "closeKeys":
          e.preventDefault();
          setKeysShown(command.kind === "showKeys");
          if (command.kind === "closeKeys") panelRef.current?.focus({ preventScroll: true });
          return;
        case "hold": {
          const proposal = currentPending(current);
          if (proposal && canAct && proposal.deadline !== null && !proposal.held) onHold(proposal.turn);
          return;
        }
        case "swallow":
          if (current && canAct) e.preventDefault();
          return;
        case "accept": {
          if (!current || !canAct) return;
          // Ours even when there is nothing to accept: a focused button must not be re-clicked.
          e.preventDefault();
          const suggested = current.suggestion && firstButtonOf(current.suggestion.action);
          if (suggested && canDecide(stateRef.current)) onDecide(suggested);
          return;
        }
        case "button":
          if (!current || !canAct) return;
          e.preventDefault();
          if (canDecide(stateRef.current)) onDecide(command.button);
          return;
      }
    };
    // Capture: the console sees the key before the focused element acts on it.
    window.addEventListener("keydown", onKey, true);
    return () => window.removeEventListener("keydown", onKey, true);
  }, [keys, onDecide, onHold, firstButtonOf, canAct, onLabelQueued]);

  const keyMap = keysShown && <KeyMap groups={domain.panel} onClose={() => setKeysShown(false)} />;

  if (!dialog) {
    return (
      <main class="console empty">
        <p>Pick a dialog on the left, or start a demo visitor.</p>
        <p class="muted">
          Press <kbd>?</kbd> for the keys.
        </p>
        {keyMap}
      </main>
    );
  }

  const enterButton = dialog.suggestion ? firstButtonOf(dialog.suggestion.action) : null;
  const override = state.override && state.override.turn >= dialog.turn - 1 ? state.override : null;

  return (
    <main
      class="console"
      aria-label={`Dialog ${dialog.id}`}
      data-dialog={dialog.id}
      data-turn={dialog.turn}
      onClick={(e) => {
        // After a click the focus goes back to the panel: a focused button would otherwise
        // take the next Enter or Space as another click on itself.
        const target = e.target as HTMLElement;
        if (target.closest("button, summary") && !target.closest(".keymap, [data-label-queue]")) panelRef.current?.focus({ preventScroll: true });
      }}
    >
      <header class="console-header">
        <h2>
          {dialog.robot} · dialog {dialog.id}
        </h2>
        <span class="turn" data-testid="turn">
          turn {dialog.turn}
          {dialog.done ? " · ended" : ""}
        </span>
        {dialog.exhibit && (
          <span class="exhibit" data-testid="exhibit" title="Where the robot stands">
            at {dialog.exhibit}
          </span>
        )}
        {dialog.stale && !dialog.done && (
          <span class="stale-badge" data-testid="stale" title="The robot has been silent for a long time">
            stale
          </span>
        )}
        <ModeSwitch
          mode={dialog.mode}
          beta={dialog.beta}
          disabled={!canAct || dialog.done || connection !== "online"}
          onChange={onMode}
        />
        {canAct && !dialog.done && (
          <span class="lifecycle">
            {dialog.demo && (
              <button type="button" class="stop-demo" onClick={onStopDemo} title="Stop the demo robot and end its dialog">
                Stop demo
              </button>
            )}
            <button
              type="button"
              class="end-dialog"
              onClick={() => onEnd(dialog.stale ? "stale" : "wizard")}
              title="End this dialog now (the robot's next poll hears it has ended)"
            >
              End dialog
            </button>
          </span>
        )}
      </header>
      {dialog.mode === "dagger" && !dialog.done && (
        <p class="dagger-turn" data-teacher-turn={String(currentTurn(dialog).teacherTurn)}>
          β = {dialog.beta ?? "?"} ·{" "}
          {currentTurn(dialog).teacherTurn === false
            ? "the policy acts this turn; your click is its label"
            : currentTurn(dialog).teacherTurn
              ? "your click runs this turn"
              : "waiting for the turn"}
        </p>
      )}
      {!canAct && (
        <p class="read-only" role="note">
          Watching only: wizards decide (your role may label turns in the workbench).
        </p>
      )}
      {notice && (
        <p class="notice" role="alert">
          {notice}
        </p>
      )}
      <div class="console-top">
        <Heard dialog={dialog} />
        <SuggestionBox suggestion={dialog.suggestion} domain={domain}>
          {canAct && (
            <EnterHint
              button={enterButton}
              decided={!canDecide(state) && !dialog.done}
              done={dialog.done}
              onShowKeys={() => setKeysShown(true)}
            />
          )}
        </SuggestionBox>
        {pending && (
          <div class="autonomy" aria-label="Supervised">
            <ServerCountdown pending={pending} canAct={canAct} onHold={() => onHold(pending.turn)} />
          </div>
        )}
      </div>
      {canAct && (
        // Space is reserved for the prompt, so it never pushes the panel down.
        <div class="override-slot">
          {override ? (
            <OverridePrompt key={override.turn} override={override} onReason={onReason} />
          ) : (
            <span class="muted">Choosing anything but the suggestion asks why, here.</span>
          )}
        </div>
      )}
      <Panel
        groups={domain.panel}
        suggestion={dialog.suggestion}
        click={state.click}
        turn={dialog.turn}
        disabled={!canAct || !canDecide(state)}
        enterButton={canAct && canDecide(state) ? (enterButton?.id ?? null) : null}
        panelRef={panelRef}
        said={said}
        onDecide={(b) => onDecide(b)}
      />
      {(queue.length > 0 || dialog.mode !== "wizard") && (
        <LabelQueue items={queue} domain={domain} queueRef={queueRef} onLabel={onLabelQueued} />
      )}
      <div class="console-bottom">
        <BeliefBars belief={dialog.belief} variables={domain.variables} />
        <div class="history">
          <BeliefTrajectory dialog={dialog} initial={initialBelief} />
          <Timeline dialog={dialog} />
        </div>
      </div>
      {keyMap}
    </main>
  );
}
