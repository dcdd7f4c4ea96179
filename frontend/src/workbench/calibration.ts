/**
 * Pure shaping of a Table 3's calibration and stored retrain facts for the workbench
 * (kept apart from the DOM so it is testable).
 */
import type uPlot from "uplot";

export interface Bin {
  low: number;
  high: number;
  turns: number;
  confidence: number;
  accuracy: number;
}

export interface ReliabilityColumns {
  /** x = mean confidence of a bin, series 1 = its accuracy, series 2 = the diagonal y = x. */
  data: uPlot.AlignedData;
  /** Turns of the bin at each x (null at the diagonal's own end points 0 and 1). */
  turns: (number | null)[];
}

/** The reliability curve as uPlot columns: the bins at their mean confidence, the diagonal
 * (perfect calibration) from 0 to 1 through the same x values so it draws straight. */
export function reliabilityColumns(bins: readonly Bin[]): ReliabilityColumns {
  const at = new Map<number, Bin>();
  for (const b of bins) at.set(b.confidence, b);
  const xs = [...new Set([0, 1, ...at.keys()])].sort((p, q) => p - q);
  return {
    data: [xs, xs.map((x) => at.get(x)?.accuracy ?? null), xs],
    turns: xs.map((x) => at.get(x)?.turns ?? null),
  };
}

/** A point's radius in CSS pixels: its area grows with its turns (3 px for none, 12 for the largest bin). */
export function pointRadius(turns: number, largest: number): number {
  if (largest <= 0 || turns <= 0) return 3;
  return 3 + 9 * Math.sqrt(Math.min(turns, largest) / largest);
}

export interface ThetaChoice {
  chosen: string;
  reason: string;
  kept_accuracy: number | null;
  em_accuracy: number | null;
}

const num = (v: unknown): number | null => (typeof v === "number" && Number.isFinite(v) ? v : null);

/** The θ a version acts under and why, from its stored retrain metrics (null for versions
 * stored before the choice was recorded, or not retrained). */
export function thetaChoiceOf(stored: Record<string, unknown> | undefined): ThetaChoice | null {
  const raw = stored?.["theta_choice"];
  if (!raw || typeof raw !== "object") return null;
  const c = raw as Record<string, unknown>;
  if (typeof c["chosen"] !== "string") return null;
  return { chosen: c["chosen"], reason: typeof c["reason"] === "string" ? c["reason"] : "", kept_accuracy: num(c["kept_accuracy"]), em_accuracy: num(c["em_accuracy"]) };
}

/** "EM's new θ" / "the θ its wizards saw", for the card's sentence. */
export function thetaName(chosen: string): string {
  if (chosen === "em") return "EM's new θ";
  if (chosen === "kept") return "the θ its wizards saw";
  return chosen;
}

/** The ECE measured when the version was trained, on its retrain's held-out dialogs. */
export function storedCalibration(stored: Record<string, unknown> | undefined): { ece: number; turns: number } | null {
  const raw = stored?.["held_out_calibration"];
  if (!raw || typeof raw !== "object") return null;
  const c = raw as Record<string, unknown>;
  const ece = num(c["ece"]);
  const turns = num(c["turns"]);
  return ece === null || turns === null ? null : { ece, turns };
}

export const ECE_EXPLAINED =
  "Expected calibration error: the turn-weighted mean of |accuracy − confidence| over the bins. 0 means a suggestion shown at 80% is the wizard's choice 80% of the time.";
