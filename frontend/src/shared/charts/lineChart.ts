/**
 * A small imperative uPlot line chart (create, `update`, `destroy`), knowing nothing of
 * what it draws (the workbench's figures use it; workbench/LineChartView is their thin
 * Preact wrapper). The series set is fixed per chart: the wrapper rebuilds the chart when
 * the series' labels change.
 */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { seriesStyles } from "./palette";

export interface LineChartOptions {
  xLabel: string;
  yRange?: [number, number];
  series: string[];
  width: number;
  height?: number;
  points?: boolean;
  /** Ticks at exactly these x values, labelled "v<id>" (version axes). */
  versionTicks?: number[];
}

export class LineChart {
  private readonly plot: uPlot;

  constructor(container: HTMLElement, options: LineChartOptions) {
    const styles = seriesStyles(options.series.length);
    const ticks = options.versionTicks;
    const xAxis: uPlot.Axis = ticks
      ? { label: options.xLabel, size: 30, labelSize: 14, splits: () => ticks, values: (_u, splits) => splits.map((v) => `v${v}`) }
      : // Every x here counts something (turns, versions, dialogs): integer ticks only.
        { label: options.xLabel, size: 30, labelSize: 14, incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000] };
    this.plot = new uPlot(
      {
        width: options.width,
        height: options.height ?? 180,
        legend: { show: true, live: false },
        cursor: { show: false },
        scales: { x: { time: false }, y: options.yRange ? { range: options.yRange } : { auto: true } },
        axes: [xAxis, { size: 40 }],
        series: [
          {},
          ...options.series.map((label, i) => ({
            label,
            ...styles[i],
            width: 2,
            spanGaps: false,
            points: { show: options.points ?? true, size: 5 },
          })),
        ],
      },
      [[], ...options.series.map(() => [])],
      container,
    );
  }

  update(data: uPlot.AlignedData): void {
    this.plot.setData(data);
  }

  destroy(): void {
    this.plot.destroy();
  }
}
