/** The button panel derived from the domain: which key triggers which button, and how the
 * suggestion and its alternatives mark the buttons. */
import type { DomainView, PanelButtonView, SuggestionView } from "./types";

export interface KeyBinding {
  key: string;
  button: PanelButtonView;
}

/** Keys the console keeps for itself: Escape holds the countdown, Enter accepts, ? shows the
 * key map (see keys.ts). */
const RESERVED = new Set(["escape", "enter", " ", "tab", "?"]);
const SPARE_KEYS = "1234567890bcdghijklnstuvwyz".split("");

/**
 * Give every button a key: the domain's shortcut where it has one (first binding wins, so the
 * key cap never lies), and for the rest the next spare key in panel order, so the same domain
 * always yields the same keys.
 */
export function assignShortcuts(domain: DomainView): DomainView {
  const used = new Set<string>();
  const groups = domain.panel.map((group) => ({
    ...group,
    buttons: group.buttons.map((button) => {
      const key = button.shortcut.trim().toLowerCase();
      if (key && !used.has(key) && !RESERVED.has(key)) {
        used.add(key);
        return { ...button, shortcut: key };
      }
      return { ...button, shortcut: "" };
    }),
  }));
  const spare = SPARE_KEYS.filter((k) => !used.has(k));
  for (const group of groups) {
    for (const button of group.buttons) {
      if (!button.shortcut) button.shortcut = spare.shift() ?? "";
    }
  }
  return { ...domain, panel: groups };
}

/** Lower-cased shortcut → button (after assignShortcuts every key is unique). */
export function shortcutMap(domain: DomainView): Map<string, PanelButtonView> {
  const map = new Map<string, PanelButtonView>();
  for (const group of domain.panel) {
    for (const button of group.buttons) {
      const key = button.shortcut.trim().toLowerCase();
      if (key && !map.has(key)) map.set(key, button);
    }
  }
  return map;
}

export interface KeyInput {
  key: string;
  ctrlKey: boolean;
  metaKey: boolean;
  altKey: boolean;
  /** The element the key went to is a text field: typing there is not a shortcut. */
  inTextField: boolean;
}

export function buttonForKey(map: Map<string, PanelButtonView>, input: KeyInput): PanelButtonView | null {
  if (input.ctrlKey || input.metaKey || input.altKey || input.inTextField) return null;
  return map.get(input.key.toLowerCase()) ?? null;
}

export type Rank = "suggested" | "alternative" | null;

/** The suggested act and the next two of the ranking (the top-3 shown to the wizard). */
export function rankOf(act: string, suggestion: SuggestionView | null): { rank: Rank; p: number | null } {
  if (!suggestion) return { rank: null, p: null };
  if (suggestion.action === act) return { rank: "suggested", p: suggestion.confidence };
  const alternatives = topAlternatives(suggestion, 3);
  const hit = alternatives.find((r) => r.action === act);
  return hit ? { rank: "alternative", p: hit.p } : { rank: null, p: null };
}

export function topAlternatives(suggestion: SuggestionView, k: number): { action: string; p: number }[] {
  return suggestion.ranking.filter((r) => r.action !== suggestion.action).slice(0, Math.max(0, k - 1));
}

export function actLabel(domain: DomainView, act: string): string {
  return domain.systemActs.find((a) => a.name === act)?.label ?? act;
}

/** The sentences (panel buttons) already said in this dialog: each one's last turn. */
export function saidSentences(turns: { turn: number; speechAct: string | null; action: string | null }[]): Map<string, number> {
  const said = new Map<string, number>();
  for (const t of turns) {
    if (t.action && t.speechAct) said.set(t.speechAct, Math.max(said.get(t.speechAct) ?? 0, t.turn));
  }
  return said;
}

/**
 * The sentence Enter (and the countdown) sends for `act`: the first of the act's buttons not
 * said yet in this dialog, else the one said longest ago, so the robot does not repeat itself.
 */
export function defaultButton(groups: { buttons: PanelButtonView[] }[], act: string, said: Map<string, number>): PanelButtonView | null {
  const buttons = groups.flatMap((g) => g.buttons).filter((b) => b.act === act);
  if (buttons.length === 0) return null;
  const unsaid = buttons.find((b) => !said.has(b.id));
  if (unsaid) return unsaid;
  return buttons.reduce((oldest, b) => ((said.get(b.id) ?? 0) < (said.get(oldest.id) ?? 0) ? b : oldest));
}
