import { useEffect, useState } from "preact/hooks";
import type { AutonomySettings, CountdownPlan } from "../state/autonomy";
import { remainingMs } from "../state/autonomy";
import type { SystemActView } from "../state/types";

/** The visible countdown to the suggestion executing by itself; Escape or the button stops it. */
export function Countdown({ plan, onExpire, onCancel }: { plan: CountdownPlan; onExpire: () => void; onCancel: () => void }) {
  const [now, setNow] = useState(() => Date.now());
  useEffect(() => {
    const timer = setInterval(() => setNow(Date.now()), 100);
    return () => clearInterval(timer);
  }, [plan.deadline]);
  const left = remainingMs(plan, now);
  useEffect(() => {
    if (left <= 0) onExpire();
  }, [left <= 0]);
  return (
    <div class="countdown" role="timer" aria-live="off" data-action={plan.action}>
      <span>
        <code>{plan.action}</code> executes in <strong>{(left / 1000).toFixed(1)} s</strong>
      </span>
      <button type="button" onClick={onCancel}>
        Hold (Esc)
      </button>
    </div>
  );
}

export function AutonomySettingsForm({
  settings,
  acts,
  onChange,
}: {
  settings: AutonomySettings;
  acts: SystemActView[];
  onChange: (settings: AutonomySettings) => void;
}) {
  return (
    <details class="autonomy-settings">
      <summary>Supervised autonomy</summary>
      <label>
        <input
          type="checkbox"
          checked={settings.supervised}
          onChange={(e) => onChange({ ...settings, supervised: (e.target as HTMLInputElement).checked })}
        />
        accept the suggestion after
        <input
          type="number"
          min={0.5}
          max={30}
          step={0.5}
          value={settings.countdownMs / 1000}
          onChange={(e) => {
            const seconds = Number((e.target as HTMLInputElement).value);
            if (seconds >= 0.5) onChange({ ...settings, countdownMs: seconds * 1000 });
          }}
        />
        s unless I override
      </label>
      <fieldset>
        <legend>never auto-execute</legend>
        {acts.map((act) => (
          <label key={act.name} class="never-auto">
            <input
              type="checkbox"
              name={`never-auto-${act.name}`}
              checked={settings.neverAuto.includes(act.name)}
              onChange={(e) => {
                const on = (e.target as HTMLInputElement).checked;
                const rest = settings.neverAuto.filter((a) => a !== act.name);
                onChange({ ...settings, neverAuto: on ? [...rest, act.name] : rest });
              }}
            />
            {act.name}
          </label>
        ))}
      </fieldset>
    </details>
  );
}
