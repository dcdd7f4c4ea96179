import { useEffect, useRef } from "preact/hooks";
import type { Bin } from "./calibration";
import { ReliabilityChart } from "./reliabilityChart";

/** Mounts a ReliabilityChart once; new bins go through update(). */
export function ReliabilityChartView({ bins, name = "reliability" }: { bins: readonly Bin[]; name?: string }) {
  const host = useRef<HTMLDivElement>(null);
  const chart = useRef<ReliabilityChart | null>(null);

  useEffect(() => {
    if (!host.current) return undefined;
    chart.current = new ReliabilityChart(host.current, Math.max(260, Math.min(420, host.current.clientWidth - 8)));
    chart.current.update(bins);
    return () => {
      chart.current?.destroy();
      chart.current = null;
    };
  }, []);

  useEffect(() => {
    chart.current?.update(bins);
  }, [bins]);

  return <div class="wb-chart wb-reliability" ref={host} role="img" aria-label={`${name}: accuracy against confidence`} data-chart={name} />;
}
