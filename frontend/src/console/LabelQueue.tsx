import type { RefObject } from "preact";
import type { Belief, DomainView, UnlabeledTurnView } from "./types";

const pct = (p: number) => `${(p * 100).toFixed(0)}%`;

/** The most likely state of each hidden variable: the belief in one line. */
function beliefLine(belief: Belief | null, domain: DomainView): string {
  if (!belief) return "initial belief";
  return domain.variables
    .filter((v) => v.kind === "goal" && belief[v.name])
    .map((v) => {
      const dist = belief[v.name] ?? {};
      const [state, p] = Object.entries(dist).reduce((best, entry) => (entry[1] > best[1] ? entry : best), ["", -1]);
      return `${v.name}=${state} ${pct(p)}`;
    })
    .join(" · ");
}

/**
 * Policy turns nobody has labelled yet (dagger β coin, autonomous), oldest first. The robot
 * goes on; the wizard labels at their own pace: focus an item (click or Tab), then Enter
 * agrees with the act the policy took and an act's key labels it with that act.
 */
export function LabelQueue({
  items,
  domain,
  queueRef,
  onLabel,
}: {
  items: UnlabeledTurnView[];
  domain: DomainView;
  queueRef: RefObject<HTMLElement | null>;
  onLabel: (item: UnlabeledTurnView, action: string) => void;
}) {
  return (
    <section class="label-queue" aria-label="To label" data-label-queue ref={queueRef}>
      <h3>
        To label <span class="count" data-testid="queue-count">{items.length}</span>
      </h3>
      {items.length === 0 ? (
        <p class="muted">Every policy turn is labelled.</p>
      ) : (
        <>
          <p class="muted queue-help">
            Focus a turn, then <kbd>Enter</kbd> agrees with the policy's act; an act's key labels it with that act.
          </p>
          <ol>
            {items.map((item) => (
              <li key={`${item.dialogId}:${item.turn}`}>
                <button
                  type="button"
                  class="queue-item"
                  data-queue-item={`${item.dialogId}:${item.turn}`}
                  data-turn={item.turn}
                  data-act={item.action}
                  title="Enter: agree · an act's key: label with that act"
                  onKeyDown={(e) => {
                    // Enter here is handled by the console's key model (agree), never a click.
                    if (e.key === " ") e.preventDefault();
                  }}
                  onDblClick={() => onLabel(item, item.action)}
                >
                  <span class="queue-turn">turn {item.turn}</span>
                  <code class="queue-act">{item.action}</code>
                  {item.confidence !== null && <span class="queue-p">{pct(item.confidence)}</span>}
                  <span class="queue-belief">{beliefLine(item.belief, domain)}</span>
                </button>
              </li>
            ))}
          </ol>
        </>
      )}
    </section>
  );
}
