/** Per-act differences of two Table 3s scored on the same dialogs (pure, testable). */
export interface Table3Like {
  labels: string[];
  per_act: Record<string, { precision: number; recall: number; support: number } | undefined>;
}

export interface ActDifference {
  act: string;
  support: number;
  precision: [number | null, number | null];
  recall: [number | null, number | null];
  /** b − a; null when one table has no figure for the act. */
  precisionDelta: number | null;
  recallDelta: number | null;
}

const delta = (a: number | null, b: number | null): number | null => (a === null || b === null ? null : b - a);

/** Every act of either table (a's order first, then b's new ones) with both figures and b − a.
 * An act missing from one table was neither a label nor that policy's prediction there. */
export function actDifferences(a: Table3Like, b: Table3Like): ActDifference[] {
  const acts = [...a.labels, ...b.labels.filter((x) => !a.labels.includes(x))];
  return acts.map((act) => {
    const pa = a.per_act[act];
    const pb = b.per_act[act];
    const precision: [number | null, number | null] = [pa?.precision ?? null, pb?.precision ?? null];
    const recall: [number | null, number | null] = [pa?.recall ?? null, pb?.recall ?? null];
    return { act, support: pa?.support ?? pb?.support ?? 0, precision, recall, precisionDelta: delta(...precision), recallDelta: delta(...recall) };
  });
}

/** "+0.12", "−0.05", "±0.00", "–" for a missing one. */
export function signed(value: number | null, digits = 2): string {
  if (value === null) return "–";
  const text = Math.abs(value).toFixed(digits);
  if (Number(text) === 0) return `±${text}`;
  return value > 0 ? `+${text}` : `−${text}`;
}

/** The default pair to compare: the two newest trained versions (older first), or the one twice. */
export function defaultPair(ids: readonly number[]): [number, number] | null {
  const sorted = [...ids].sort((p, q) => p - q);
  if (!sorted.length) return null;
  const b = sorted[sorted.length - 1]!;
  return [sorted.length > 1 ? sorted[sorted.length - 2]! : b, b];
}
