/** Reconnect delays: exponential from `baseMs`, capped, with optional jitter so that many
 * consoles do not reconnect to a restarted server in the same millisecond. */
export function reconnectDelay(
  attempt: number,
  baseMs = 250,
  capMs = 5000,
  random: () => number = () => 0.5,
): number {
  const exponential = Math.min(capMs, baseMs * 2 ** Math.max(0, attempt));
  return Math.round(exponential * (0.75 + 0.5 * random()));
}
