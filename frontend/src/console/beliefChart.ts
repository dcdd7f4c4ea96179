/**
 * The goal belief over the turns of a dialog, drawn on a canvas by uPlot. An imperative class
 * (create once, `update` with new data, `destroy`) so that a live dialog redraws without
 * rebuilding the chart; the Preact component around it stays thin.
 */
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { DialogView } from "./types";

export interface TrajectorySeries {
  label: string;
  variable: string;
  state: string;
  stroke: string;
}

export const GOAL_SERIES: TrajectorySeries[] = [
  { label: "P(g_more=true)", variable: "g_more", state: "true", stroke: "#2f7ed8" },
  { label: "P(g_quest=true)", variable: "g_quest", state: "true", stroke: "#d8772f" },
];

/** Columns for uPlot: x = turn (0 is the initial belief), one y column per series. */
export function trajectoryData(dialog: DialogView, series: TrajectorySeries[], initial: DialogView["belief"] | null): uPlot.AlignedData {
  const rows: { turn: number; belief: DialogView["belief"] }[] = [];
  if (initial) rows.push({ turn: 0, belief: initial });
  for (const t of dialog.turns) if (t.belief) rows.push({ turn: t.turn, belief: t.belief });
  const xs = rows.map((r) => r.turn);
  const ys = series.map((s) => rows.map((r) => r.belief[s.variable]?.[s.state] ?? null));
  return [xs, ...ys];
}

export class BeliefChart {
  private readonly plot: uPlot;

  constructor(container: HTMLElement, series: TrajectorySeries[], width: number, height = 140) {
    const options: uPlot.Options = {
      width,
      height,
      legend: { show: true, live: false },
      cursor: { show: false },
      scales: {
        // At least ten turns wide, so the first points do not sit alone in the middle.
        x: { time: false, range: (_u, _min, max) => [0, Math.max(10, Math.ceil(max ?? 0))] },
        y: { range: [0, 1] },
      },
      axes: [
        { label: "turn", size: 30, labelSize: 14, incrs: [1, 2, 5, 10, 20] },
        { size: 36, incrs: [0.25, 0.5] },
      ],
      series: [{}, ...series.map((s) => ({ label: s.label, stroke: s.stroke, width: 2, points: { size: 5 } }))],
    };
    this.plot = new uPlot(options, [[], ...series.map(() => [])], container);
  }

  update(data: uPlot.AlignedData): void {
    this.plot.setData(data);
  }

  resize(width: number, height: number): void {
    this.plot.setSize({ width, height });
  }

  destroy(): void {
    this.plot.destroy();
  }
}
