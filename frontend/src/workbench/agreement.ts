/** Cohen's κ as the workbench says it, including why it is sometimes undefined. */
import type { Agreement } from "./reviewApi";

const fixed = (x: number | null | undefined) => (x === null || x === undefined ? "n/a" : x.toFixed(3));
const turns = (n: number) => `${n} common turn${n === 1 ? "" : "s"}`;

export function kappaSummary(a: Agreement): string {
  return `κ = ${fixed(a.kappa)} on ${turns(a.n_turns)} (observed agreement ${fixed(a.observed_agreement)})`;
}

/**
 * Why κ is undefined, when it is: κ = (pₒ − pₑ) / (1 − pₑ) needs two turns both reviewers
 * labelled, and chance agreement pₑ below 1 (not both reviewers using one and the same act).
 */
export function kappaUndefinedBecause(a: Agreement): string | null {
  if (a.kappa !== null && a.kappa !== undefined) return null;
  if (a.n_turns === 0) return "κ is undefined: no turn was labelled by both reviewers.";
  if (a.n_turns < 2) return `κ is undefined: it needs at least 2 turns labelled by both reviewers, and they share only ${a.n_turns}.`;
  return (
    "κ is undefined: on every common turn both reviewers gave one and the same act, so the agreement expected by chance " +
    "(pₑ) is 1 and κ = (pₒ − pₑ) / (1 − pₑ) divides by zero. Compare on turns with more than one act."
  );
}

export const KAPPA_FORMULA =
  "Cohen's κ = (pₒ − pₑ) / (1 − pₑ): pₒ the share of common turns both reviewers labelled alike, pₑ the share expected by chance from how often each used each act.";
