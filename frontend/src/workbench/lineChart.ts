/**
 * A small imperative uPlot line chart (create, `update`, `destroy`) for the workbench's
 * figures; `LineChartView` is the thin Preact wrapper. The series set is fixed per chart:
 * the wrapper rebuilds the chart when the series' labels change.
 */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";

const PALETTE = ["#2f7ed8", "#d8772f", "#1f9d55", "#c0392b", "#8e44ad", "#16a085", "#7f8c8d", "#e0a800"];

export interface LineChartOptions {
  xLabel: string;
  yRange?: [number, number];
  series: string[];
  width: number;
  height?: number;
  points?: boolean;
}

export class LineChart {
  private readonly plot: uPlot;

  constructor(container: HTMLElement, options: LineChartOptions) {
    this.plot = new uPlot(
      {
        width: options.width,
        height: options.height ?? 180,
        legend: { show: true, live: false },
        cursor: { show: false },
        scales: { x: { time: false }, y: options.yRange ? { range: options.yRange } : { auto: true } },
        // Every x here counts something (turns, versions, dialogs): integer ticks only.
        axes: [{ label: options.xLabel, size: 30, labelSize: 14, incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000] }, { size: 40 }],
        series: [
          {},
          ...options.series.map((label, i) => ({
            label,
            stroke: PALETTE[i % PALETTE.length],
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
