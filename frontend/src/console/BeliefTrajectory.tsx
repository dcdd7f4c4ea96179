import { useEffect, useRef } from "preact/hooks";
import { BeliefChart, GOAL_SERIES, trajectoryData } from "./beliefChart";
import type { Belief, DialogView } from "./types";

/** Thin wrapper: mounts a BeliefChart and feeds it the dialog's belief history. */
export function BeliefTrajectory({ dialog, initial }: { dialog: DialogView; initial: Belief | null }) {
  const host = useRef<HTMLDivElement>(null);
  const chart = useRef<BeliefChart | null>(null);

  useEffect(() => {
    if (!host.current) return undefined;
    chart.current = new BeliefChart(host.current, GOAL_SERIES, Math.max(240, host.current.clientWidth));
    return () => {
      chart.current?.destroy();
      chart.current = null;
    };
  }, []);

  useEffect(() => {
    chart.current?.update(trajectoryData(dialog, GOAL_SERIES, initial));
  }, [dialog, initial]);

  return <div class="trajectory" ref={host} aria-label="Goal belief over the turns" role="img" />;
}
