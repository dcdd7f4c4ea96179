import { OVERRIDE_REASONS } from "../state/types";

/** After an override, one click says why; it is stored with the turn's label. */
export function OverridePrompt({
  override,
  onReason,
}: {
  override: { turn: number; action: string; suggested: string; reason: string | null };
  onReason: (reason: string) => void;
}) {
  return (
    <div class="override" role="group" aria-label={`Why not ${override.suggested}?`}>
      <span>
        Overrode <code>{override.suggested}</code> with <code>{override.action}</code> — why?
      </span>
      {OVERRIDE_REASONS.map(({ reason, text }) => (
        <button
          type="button"
          key={reason}
          class={override.reason === reason ? "reason chosen" : "reason"}
          aria-pressed={override.reason === reason}
          onClick={() => onReason(reason)}
        >
          {text}
        </button>
      ))}
    </div>
  );
}
