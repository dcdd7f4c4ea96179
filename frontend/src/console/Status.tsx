import type { ComponentChildren } from "preact";
import type { ConnectionState } from "./live";
import { actLabel, topAlternatives } from "./panelModel";
import { lastHeard } from "./timelineModel";
import type { DialogView, DomainView, PanelButtonView, SuggestionView } from "./types";

const pct = (p: number) => `${(p * 100).toFixed(0)}%`;

/**
 * The header's indicator: "live" only while the event stream is open and the browser has a
 * network (an open EventSource can outlive the network for a while without an error).
 */
export function ConnectionBadge({ state, browserOnline, queued }: { state: ConnectionState; browserOnline: boolean; queued: number }) {
  const shown: ConnectionState = browserOnline ? state : "offline";
  const text = !browserOnline
    ? "○ offline — no network"
    : state === "online"
      ? "● live"
      : state === "connecting"
        ? "◌ connecting…"
        : "○ offline — reconnecting";
  const title = !browserOnline
    ? "The browser reports no network; clicks are queued and sent when it is back."
    : state === "online"
      ? "The live event stream is open."
      : "The live event stream is closed; reconnecting. Clicks are queued meanwhile.";
  return (
    <span class={`connection connection-${shown}`} role="status" aria-live="polite" data-connection={shown} title={title}>
      {text}
      {queued > 0 && <span class="queued"> · {queued} queued</span>}
    </span>
  );
}

/** What Enter does now, under the suggestion (the panel marks the same button ↵). */
export function EnterHint({
  button,
  decided,
  done,
  onShowKeys,
}: {
  button: PanelButtonView | null;
  decided: boolean;
  done: boolean;
  onShowKeys: () => void;
}) {
  const what = done
    ? "does nothing: the dialog has ended"
    : decided
      ? "does nothing: this turn is decided"
      : button
        ? `sends ${button.act} “${button.text}”`
        : "does nothing until the policy suggests";
  return (
    // One line whatever it says, so the panel below never moves when it changes.
    <p class="enter-hint" data-testid="enter-hint" data-enter-button={button && !decided && !done ? button.id : undefined}>
      <span class="enter-what" title={`Enter ${what}`}>
        <kbd>Enter</kbd> {what}
      </span>
      <button type="button" class="link" onClick={onShowKeys}>
        <kbd>?</kbd> all keys
      </button>
    </p>
  );
}

/** What the visitor just said (the recogniser's best guesses) and how attentive they are. */
export function Heard({ dialog }: { dialog: DialogView }) {
  const turn = lastHeard(dialog);
  const acts = turn?.observation?.userActs.slice().sort((a, b) => b.p - a.p) ?? [];
  const attention = turn?.observation?.attention ?? null;
  return (
    <section class="heard" aria-label="What the visitor said">
      <h3>Visitor</h3>
      {turn ? (
        <>
          {turn.observation?.transcript && (
            <div class="heard-transcript" data-testid="transcript">
              “{turn.observation.transcript}”
            </div>
          )}
          <div class="heard-act" data-user-act={acts[0]?.action ?? ""}>
            {acts.length === 0 ? "(no speech)" : acts.map((a) => `${a.action} ${pct(a.p)}`).join(" · ")}
          </div>
          <div class="heard-attention">
            attention: {attention === null ? "unknown" : pct(attention)}
            <span class="attention-track">
              <span class="attention-fill" style={{ width: `${((attention ?? 0) * 100).toFixed(0)}%` }} />
            </span>
          </div>
          <div class="heard-turn">after turn {turn.turn}</div>
        </>
      ) : (
        <div class="heard-act">nothing yet</div>
      )}
    </section>
  );
}

export function SuggestionBox({
  suggestion,
  domain,
  children,
}: {
  suggestion: SuggestionView | null;
  domain: DomainView;
  children?: ComponentChildren;
}) {
  if (!suggestion) {
    return (
      <section class="suggestion" aria-label="Suggestion">
        <h3>Suggestion</h3>
        <div class="suggestion-none">no learned policy yet</div>
        {children}
      </section>
    );
  }
  return (
    <section class="suggestion" aria-label="Suggestion" data-suggested={suggestion.action}>
      <h3>Suggestion</h3>
      <div class="suggestion-main">
        <strong>{actLabel(domain, suggestion.action)}</strong> <code>{suggestion.action}</code> {pct(suggestion.confidence)}
      </div>
      <ol class="suggestion-alternatives" aria-label="Alternatives">
        {topAlternatives(suggestion, 3).map((r) => (
          <li key={r.action}>
            <code>{r.action}</code> {pct(r.p)}
          </li>
        ))}
      </ol>
      {children}
    </section>
  );
}
