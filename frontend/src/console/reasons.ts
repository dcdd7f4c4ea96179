/**
 * An override's reason as stored with the turn's label (`PUT …/turns/{t}/label`, `reason`):
 * one of the typed reasons, the wizard's own words, or both as "wrong_time: visitor was
 * leaving" — the typed code stays a machine-readable prefix.
 */
import { OVERRIDE_REASONS, type OverrideReason } from "./types";

/** The service keeps up to 512 characters; leave room for the typed prefix. */
export const REASON_TEXT_MAX = 400;

const CODES = new Set<string>(OVERRIDE_REASONS.map((r) => r.reason));

export function isOverrideReason(value: string): value is OverrideReason {
  return CODES.has(value);
}

export function composeReason(code: OverrideReason | null, text: string): string | null {
  const words = text.trim().slice(0, REASON_TEXT_MAX);
  if (code && words) return `${code}: ${words}`;
  return code ?? (words || null);
}

export function splitReason(reason: string | null): { code: OverrideReason | null; text: string } {
  if (!reason) return { code: null, text: "" };
  if (isOverrideReason(reason)) return { code: reason, text: "" };
  const colon = reason.indexOf(": ");
  const head = colon > 0 ? reason.slice(0, colon) : "";
  if (isOverrideReason(head)) return { code: head, text: reason.slice(colon + 2) };
  return { code: null, text: reason };
}
