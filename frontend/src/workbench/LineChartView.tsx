import { useEffect, useRef } from "preact/hooks";
import type uPlot from "uplot";
import { LineChart, type LineChartOptions } from "../shared/charts/lineChart";

/** Mounts a LineChart; a new set of series labels makes a new chart. */
export function LineChartView({
  data,
  series,
  xLabel,
  yRange,
  name,
  versionTicks,
}: {
  data: uPlot.AlignedData;
  series: string[];
  xLabel: string;
  yRange?: LineChartOptions["yRange"];
  name: string;
  versionTicks?: number[];
}) {
  const host = useRef<HTMLDivElement>(null);
  const chart = useRef<LineChart | null>(null);
  const key = [...series, "|", ...(versionTicks ?? [])].join("\u0000");

  useEffect(() => {
    if (!host.current) return undefined;
    const options: LineChartOptions = { xLabel, series, width: Math.max(320, host.current.clientWidth - 8) };
    if (yRange) options.yRange = yRange;
    if (versionTicks) options.versionTicks = versionTicks;
    chart.current = new LineChart(host.current, options);
    chart.current.update(data);
    return () => {
      chart.current?.destroy();
      chart.current = null;
    };
    // The chart is rebuilt only when its series change; data changes go through update().
  }, [key, xLabel]);

  useEffect(() => {
    chart.current?.update(data);
  }, [data]);

  return <div class="wb-chart" ref={host} role="img" aria-label={name} data-chart={name} />;
}
