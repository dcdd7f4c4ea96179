/**
 * The console's one keyboard model, as a pure function of the key and where it went.
 *
 * Enter accepts the shown suggestion wherever the focus is: a button keeps the focus after a
 * mouse click, and the browser's own "Enter clicks the focused button" once stored the
 * previous turn's act (or re-sent a mode switch) as the wizard's choice. Only a text field
 * (where Enter submits what was typed) and the page header (log out, workbench link) keep
 * the browser's meaning of Enter.
 */
import { buttonForKey } from "./panelModel";
import type { PanelButtonView } from "./types";

/** Where the key went: a text field, the header's controls, or anywhere else. */
export type KeyTarget = "text" | "native" | "other";

export type KeyCommand =
  /** Send the suggestion's button for the current turn. */
  | { kind: "accept" }
  /** Hold the server's supervised countdown of this turn (Esc). */
  | { kind: "hold" }
  | { kind: "showKeys" }
  | { kind: "closeKeys" }
  | { kind: "button"; button: PanelButtonView }
  /** Ours, but nothing to do (a held-down key repeating): only keep the browser from acting. */
  | { kind: "swallow" };

export interface KeyPress {
  key: string;
  ctrlKey: boolean;
  metaKey: boolean;
  altKey: boolean;
  repeat: boolean;
  target: KeyTarget;
  /** The key map overlay is open: it takes Esc, ? and Enter (close) and ignores the rest. */
  keysShown: boolean;
}

export const HELP_KEY = "?";

/** What a key press means to the console; null leaves it to the browser. */
export function commandForKey(shortcuts: Map<string, PanelButtonView>, press: KeyPress): KeyCommand | null {
  if (press.keysShown) {
    if (press.key === "Escape" || press.key === HELP_KEY || press.key === "Enter") return { kind: "closeKeys" };
    return null;
  }
  if (press.key === "Escape") return { kind: "hold" };
  if (press.target === "text" || press.ctrlKey || press.metaKey || press.altKey) return null;
  if (press.key === HELP_KEY) return { kind: "showKeys" };
  if (press.key === "Enter") {
    if (press.target === "native") return null;
    // A held Enter must not accept the next turn's suggestion as soon as it appears.
    return press.repeat ? { kind: "swallow" } : { kind: "accept" };
  }
  const button = buttonForKey(shortcuts, { ...press, inTextField: false });
  if (!button) return null;
  return press.repeat ? { kind: "swallow" } : { kind: "button", button };
}

const NON_TEXT_INPUTS = new Set(["button", "submit", "reset", "checkbox", "radio", "range", "color", "file", "image"]);

/** Classify the element a key went to (the DOM side of `commandForKey`). */
export function keyTargetOf(target: EventTarget | null): KeyTarget {
  const el = target as HTMLElement | null;
  if (!el || typeof el.closest !== "function") return "other";
  if (el.isContentEditable || el.tagName === "TEXTAREA" || el.tagName === "SELECT") return "text";
  if (el.tagName === "INPUT" && !NON_TEXT_INPUTS.has((el as HTMLInputElement).type)) return "text";
  if (el.closest("[data-native-keys]")) return "native";
  return "other";
}

/** One line per key for the key map overlay: Enter, Esc, ?, then every button's key. */
export interface KeyMapEntry {
  keys: string;
  does: string;
  act?: string;
}

export function keyMapEntries(groups: { title: string; buttons: PanelButtonView[] }[]): { title: string; entries: KeyMapEntry[] }[] {
  const general: KeyMapEntry[] = [
    { keys: "Enter", does: "accept the suggestion (sends the highlighted ↵ button), wherever the focus is — except in a text field" },
    { keys: "Esc", does: "hold the server's supervised countdown of this turn; close this key map" },
    { keys: HELP_KEY, does: "show or hide this key map" },
  ];
  return [
    { title: "Console", entries: general },
    ...groups.map((group) => ({
      title: group.title,
      entries: group.buttons
        .filter((b) => b.shortcut)
        .map((b) => ({ keys: b.shortcut, does: b.text, act: b.act })),
    })),
  ];
}
