/**
 * The reliability curve of a version's suggestions as a small imperative uPlot chart
 * (create, `update`, `destroy`); `ReliabilityChartView` is the thin Preact wrapper.
 * x = the top suggestion's mean confidence in a bin, y = how often the wizard chose it;
 * the dashed diagonal is perfect calibration. Each bin's point is drawn by a hook, its
 * area by its turns and labelled with them.
 */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { pointRadius, reliabilityColumns, type Bin } from "./calibration";
import { seriesStyles } from "../shared/charts/palette";

export class ReliabilityChart {
  private readonly plot: uPlot;
  private turns: (number | null)[] = [];

  constructor(container: HTMLElement, width: number, height = 220) {
    const [curve] = seriesStyles(1);
    const stroke = curve!.stroke;
    const unit: uPlot.Axis = { size: 36, labelSize: 14, incrs: [0.1, 0.2, 0.25, 0.5] };
    this.plot = new uPlot(
      {
        width,
        height,
        legend: { show: true, live: false },
        cursor: { show: false },
        // Room for a bin's circle at (1, 1), the top right corner, and its label.
        padding: [18, 28, 0, 0],
        scales: { x: { time: false, range: [0, 1] }, y: { range: [0, 1] } },
        axes: [
          { ...unit, label: "confidence of the suggestion" },
          { ...unit, label: "accuracy", size: 40 },
        ],
        series: [
          {},
          { label: "accuracy per bin (point area: turns)", stroke, width: 2, spanGaps: true, points: { show: false } },
          { label: "perfectly calibrated", stroke: "#9aa5b1", width: 1, dash: [5, 4], points: { show: false } },
        ],
        hooks: { draw: [(u) => this.drawPoints(u, stroke)] },
      },
      [[], [], []],
      container,
    );
  }

  update(bins: readonly Bin[]): void {
    const { data, turns } = reliabilityColumns(bins);
    this.turns = turns;
    this.plot.setData(data);
  }

  destroy(): void {
    this.plot.destroy();
  }

  private drawPoints(u: uPlot, stroke: string): void {
    const xs = u.data[0];
    const ys = u.data[1]!;
    const largest = Math.max(0, ...this.turns.map((t) => t ?? 0));
    const ratio = uPlot.pxRatio;
    const ctx = u.ctx;
    ctx.save();
    ctx.font = `${11 * ratio}px sans-serif`;
    ctx.textBaseline = "bottom";
    this.turns.forEach((turns, i) => {
      const y = ys[i];
      if (turns === null || y === null || y === undefined) return;
      const cx = u.valToPos(xs[i]!, "x", true);
      const cy = u.valToPos(y, "y", true);
      const r = pointRadius(turns, largest) * ratio;
      ctx.beginPath();
      ctx.arc(cx, cy, r, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(47, 126, 216, 0.35)";
      ctx.fill();
      ctx.strokeStyle = stroke;
      ctx.lineWidth = 2 * ratio;
      ctx.stroke();
      ctx.fillStyle = "#1d2733";
      ctx.fillText(String(turns), cx + r + 2 * ratio, cy - r / 2);
    });
    ctx.restore();
  }
}
