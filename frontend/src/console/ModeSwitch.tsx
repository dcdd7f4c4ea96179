import { useEffect, useState } from "preact/hooks";
import { MODES, type Mode } from "./types";

const MODE_HINTS: Record<Mode, string> = {
  wizard: "you decide every turn",
  dagger: "a β coin decides whether your click or the policy's act runs; every click is a label",
  supervised: "the server runs the policy's proposal at its deadline unless you decide or hold first",
  autonomous: "the policy decides every turn",
};

/** Switch the watched dialog between wizard, dagger (with its β), supervised (the server
 * proposes the policy's act and commits it at a deadline) and autonomous. */
export function ModeSwitch({
  mode,
  beta,
  disabled,
  onChange,
}: {
  mode: Mode;
  beta: number | null;
  disabled: boolean;
  onChange: (mode: Mode, beta: number | null) => void;
}) {
  const [draftBeta, setDraftBeta] = useState(beta ?? 0.5);
  useEffect(() => setDraftBeta(beta ?? 0.5), [beta]);
  return (
    <div class="mode-switch" role="group" aria-label="Mode">
      {MODES.map((m) => (
        <button
          type="button"
          key={m}
          class={m === mode ? "mode active" : "mode"}
          aria-pressed={m === mode}
          disabled={disabled}
          title={MODE_HINTS[m]}
          onClick={() => m !== mode && onChange(m, m === "dagger" ? draftBeta : null)}
        >
          {m}
        </button>
      ))}
      <label class="beta">
        β
        <input
          type="number"
          min={0}
          max={1}
          step={0.1}
          value={draftBeta}
          disabled={disabled}
          onChange={(e) => {
            const value = Number((e.target as HTMLInputElement).value);
            if (value >= 0 && value <= 1) {
              setDraftBeta(value);
              if (mode === "dagger") onChange("dagger", value);
            }
          }}
        />
      </label>
    </div>
  );
}
