import { useEffect, useRef } from "preact/hooks";
import { keyMapEntries } from "./keys";
import type { PanelGroupView } from "./types";

/** The `?` overlay: every key of the console and of this domain's panel. */
export function KeyMap({ groups, onClose }: { groups: PanelGroupView[]; onClose: () => void }) {
  const closeButton = useRef<HTMLButtonElement>(null);
  useEffect(() => closeButton.current?.focus({ preventScroll: true }), []);
  return (
    <div class="keymap-backdrop" onClick={(e) => e.target === e.currentTarget && onClose()}>
      <div class="keymap" role="dialog" aria-modal="true" aria-label="Keyboard shortcuts">
        <header>
          <h2>Keys</h2>
          <button type="button" ref={closeButton} onClick={onClose}>
            Close (Esc)
          </button>
        </header>
        <div class="keymap-groups">
          {keyMapEntries(groups).map((group) => (
            <section key={group.title} aria-label={group.title}>
              <h3>{group.title}</h3>
              <table>
                <tbody>
                  {group.entries.map((entry) => (
                    <tr key={entry.keys} data-key={entry.keys}>
                      <td>
                        <kbd>{entry.keys}</kbd>
                      </td>
                      <td>
                        {entry.act && <code>{entry.act}</code>} {entry.does}
                      </td>
                    </tr>
                  ))}
                </tbody>
              </table>
            </section>
          ))}
        </div>
        <p class="muted">
          Keys do nothing while you type in a field or hold Ctrl, Alt or ⌘; a held-down key acts once.
        </p>
      </div>
    </div>
  );
}
