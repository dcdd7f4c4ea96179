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
