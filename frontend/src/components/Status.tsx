import type { ConnectionState } from "../api/live";
import { topAlternatives } from "../state/panel";
import { lastHeard } from "../state/timeline";
import type { DialogView, DomainView, SuggestionView } from "../state/types";
import { actLabel } from "../state/panel";

const pct = (p: number) => `${(p * 100).toFixed(0)}%`;

export function ConnectionBadge({ state, queued }: { state: ConnectionState; queued: number }) {
  return (
    <span class={`connection connection-${state}`} role="status" aria-live="polite" data-connection={state}>
      {state === "online" ? "● live" : state === "connecting" ? "◌ connecting…" : "○ offline — reconnecting"}
      {queued > 0 && <span class="queued"> · {queued} queued</span>}
    </span>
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

export function SuggestionBox({ suggestion, domain }: { suggestion: SuggestionView | null; domain: DomainView }) {
  if (!suggestion) {
    return (
      <section class="suggestion" aria-label="Suggestion">
        <h3>Suggestion</h3>
        <div class="suggestion-none">no learned policy yet</div>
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
    </section>
  );
}
