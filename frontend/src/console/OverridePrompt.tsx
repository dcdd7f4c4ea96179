import { useEffect, useState } from "preact/hooks";
import { REASON_TEXT_MAX, composeReason, splitReason } from "./reasons";
import { OVERRIDE_REASONS } from "./types";

export interface OverrideView {
  turn: number;
  action: string;
  suggested: string;
  reason: string | null;
}

/**
 * After an override, one click (or a few words) says why; it is stored with the turn's
 * label. It names its turn, because it stays up while the next turn is open.
 */
export function OverridePrompt({ override, onReason }: { override: OverrideView; onReason: (reason: string) => void }) {
  const stored = splitReason(override.reason);
  const [text, setText] = useState(stored.text);
  useEffect(() => setText(splitReason(override.reason).text), [override.turn]);
  const send = (reason: string | null) => {
    if (reason && reason !== override.reason) onReason(reason);
  };
  return (
    <div
      class="override"
      role="group"
      aria-label={`Turn ${override.turn}: why not ${override.suggested}?`}
      data-turn={override.turn}
    >
      <span class="override-what">
        <strong>Turn {override.turn}</strong>: sent <code>{override.action}</code>, not the suggested{" "}
        <code>{override.suggested}</code> — why?
      </span>
      {OVERRIDE_REASONS.map(({ reason, text: label }) => (
        <button
          type="button"
          key={reason}
          class={stored.code === reason ? "reason chosen" : "reason"}
          aria-pressed={stored.code === reason}
          onClick={() => send(composeReason(reason, stored.text))}
        >
          {label}
        </button>
      ))}
      <form
        class="override-text"
        onSubmit={(e) => {
          e.preventDefault();
          send(composeReason(stored.code, text));
        }}
      >
        <input
          type="text"
          aria-label={`Reason for turn ${override.turn} in your words`}
          placeholder="or in your words…"
          maxLength={REASON_TEXT_MAX}
          value={text}
          onInput={(e) => setText((e.currentTarget as HTMLInputElement).value)}
        />
        <button type="submit" class="reason" disabled={!text.trim() || text.trim() === stored.text}>
          Save reason
        </button>
      </form>
      {override.reason && (
        <span class="override-saved" data-testid="override-saved">
          ✓ sent
        </span>
      )}
    </div>
  );
}
