import type { RefObject } from "preact";
import { memo } from "preact/compat";
import type { Click } from "./dialogState";
import { rankOf } from "./panelModel";
import type { PanelButtonView, PanelGroupView, SuggestionView } from "./types";

export interface PanelProps {
  groups: PanelGroupView[];
  suggestion: SuggestionView | null;
  click: Click | null;
  turn: number;
  disabled: boolean;
  /** The button Enter sends (the suggestion's first sentence), marked ↵. */
  enterButton: string | null;
  /** The panel takes the focus back after a click, so Enter and Space never re-click. */
  panelRef: RefObject<HTMLElement | null>;
  /** Sentences already said in this dialog (button id → last turn), marked ✓. */
  said?: Map<string, number>;
  onDecide: (button: PanelButtonView) => void;
}

const STATUS_TEXT: Record<string, string> = {
  pending: "sending…",
  queued: "queued (offline)",
  executed: "executed",
  labelled: "labelled",
  failed: "failed",
};

/** The wizard's buttons, grouped by summary act; the suggestion and its alternatives marked. */
export const Panel = memo(function Panel({ groups, suggestion, click, turn, disabled, enterButton, panelRef, said, onDecide }: PanelProps) {
  const chosen = click && click.turn === turn ? click : null;
  return (
    <section class="panel" aria-label="Dialog acts" tabIndex={-1} ref={panelRef}>
      {groups.map((group) => (
        <fieldset class="panel-group" key={group.title} data-summary={group.summary}>
          <legend>{group.title}</legend>
          {group.buttons.map((button) => {
            const { rank, p } = rankOf(button.act, suggestion);
            const status = chosen && chosen.action === button.act && chosen.speechAct === button.id ? chosen.status : null;
            return (
              <button
                type="button"
                key={button.id}
                class="act-button"
                data-act={button.act}
                data-button={button.id}
                data-rank={rank ?? undefined}
                data-status={status ?? undefined}
                data-enter={button.id === enterButton ? "" : undefined}
                data-said={said?.has(button.id) ? "" : undefined}
                title={said?.has(button.id) ? `said at turn ${said.get(button.id)}` : undefined}
                aria-busy={status === "pending" || status === "queued"}
                aria-keyshortcuts={button.shortcut || undefined}
                disabled={disabled && !status}
                onClick={() => onDecide(button)}
              >
                <kbd>{button.shortcut}</kbd>
                <span class="act-name">{button.act}</span>
                <span class="act-text">
                  {said?.has(button.id) && <span class="act-said" aria-label="said already">✓ </span>}
                  {button.text}
                </span>
                {rank && p !== null && (
                  <span class="act-rank">
                    {rank === "suggested" ? "suggested " : ""}
                    {(p * 100).toFixed(0)}%
                  </span>
                )}
                {status ? (
                  <span class="act-status">{STATUS_TEXT[status]}</span>
                ) : (
                  button.id === enterButton && (
                    <span class="act-status act-enter" title="Enter sends this button">
                      ↵ Enter
                    </span>
                  )
                )}
              </button>
            );
          })}
        </fieldset>
      ))}
    </section>
  );
});
