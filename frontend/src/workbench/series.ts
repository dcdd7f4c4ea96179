/** Pure shaping of API answers into chart columns (kept apart from the DOM so it is testable). */
import type uPlot from "uplot";

export type Belief = Record<string, Record<string, number>>;

export interface SeriesSpec {
  label: string;
  variable: string;
  state: string;
}

/** x = turn (0 is b_0), one column per (variable, state); missing beliefs are gaps. */
export function beliefColumns(initial: Belief, turns: { turn: number; belief?: Belief | null }[], specs: SeriesSpec[]): uPlot.AlignedData {
  const rows: { x: number; belief: Belief | null }[] = [{ x: 0, belief: initial }];
  for (const t of turns) rows.push({ x: t.turn, belief: t.belief ?? null });
  return [rows.map((r) => r.x), ...specs.map((s) => rows.map((r) => r.belief?.[s.variable]?.[s.state] ?? null))];
}

/** The series of one variable: all its states, or P(true) of both goals for "goals". */
export function beliefSpecs(choice: string, initial: Belief): SeriesSpec[] {
  if (choice === "goals") {
    return ["g_more", "g_quest"].filter((v) => initial[v]).map((v) => ({ label: `P(${v}=true)`, variable: v, state: "true" }));
  }
  return Object.keys(initial[choice] ?? {}).map((state) => ({ label: `P(${choice}=${state})`, variable: choice, state }));
}

/** x = the version's id (as every other place names versions), y = one column per series;
 * `values[i]` belongs to `versions[i]`. */
export function versionColumns(versions: readonly number[], series: { values: (number | null)[] }[]): uPlot.AlignedData {
  const xs = [...versions];
  return [xs, ...series.map((s) => xs.map((_, i) => s.values[i] ?? null))];
}

const PALETTE = ["#2f7ed8", "#d8772f", "#1f9d55", "#c0392b", "#8e44ad", "#16a085", "#7f8c8d", "#e0a800"];
const FIRST_HUE = 212; // the palette's first colour, #2f7ed8

const gcd = (a: number, b: number): number => (b === 0 ? a : gcd(b, a % b));

/**
 * A colour per series, no two alike: Fig. 4 draws a line per conditioning case, often more
 * lines than a palette has colours. Past the palette the hues are spaced evenly round the
 * wheel and dealt out in a stride (about 0.38 of the wheel), so series next to each other
 * in the legend differ most; every other one is also darker and dashed.
 */
export function seriesStyles(n: number): { stroke: string; dash?: number[] }[] {
  if (n <= PALETTE.length) return PALETTE.slice(0, n).map((stroke) => ({ stroke }));
  let stride = Math.max(1, Math.round(n * 0.382));
  while (gcd(stride, n) !== 1) stride++;
  return Array.from({ length: n }, (_, i) => {
    if (i === 0) return { stroke: PALETTE[0]! };
    const hue = Math.round((FIRST_HUE + (((i * stride) % n) * 360) / n) % 360);
    return i % 2 ? { stroke: `hsl(${hue}, 70%, 36%)`, dash: [6, 3] } : { stroke: `hsl(${hue}, 65%, 50%)` };
  });
}
