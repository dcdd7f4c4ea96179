import { useEffect, useState } from "preact/hooks";
import { pendingText, remainingMs } from "./supervisionModel";
import type { PendingView } from "./types";

/** The server's proposal for this turn and its clock. The server commits it at the deadline
 * whether or not this console is open; the timer here only shows the time left. */
export function ServerCountdown({
  pending,
  canAct,
  onHold,
}: {
  pending: PendingView;
  canAct: boolean;
  onHold: () => void;
}) {
  const [now, setNow] = useState(() => Date.now());
  const ticking = remainingMs(pending, now) !== null;
  useEffect(() => {
    if (!ticking) return;
    const timer = setInterval(() => setNow(Date.now()), 100);
    return () => clearInterval(timer);
  }, [ticking, pending.deadline]);
  const left = remainingMs(pending, now);
  return (
    <div
      class={left === null ? "countdown idle" : "countdown"}
      role={left === null ? "status" : "timer"}
      aria-live="off"
      data-action={pending.action ?? ""}
      data-waiting-for={pending.waitingFor}
      data-held={String(pending.held)}
      data-testid="proposal"
    >
      {left === null ? (
        <span>{pendingText(pending)}</span>
      ) : (
        <span>
          <code>{pending.action}</code> {left > 0 ? "executes in " : "executing "}
          <strong>{left > 0 ? `${(left / 1000).toFixed(1)} s` : "now"}</strong>
        </span>
      )}
      {canAct && left !== null && (
        <button type="button" class="hold" onClick={onHold} title="Stop the server's clock until you decide">
          Hold (Esc)
        </button>
      )}
    </div>
  );
}
