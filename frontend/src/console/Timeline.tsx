import { timelineRows } from "./timelineModel";
import type { DialogView } from "./types";

const pct = (p: number | null) => (p === null ? "" : `${(p * 100).toFixed(0)}%`);

/** The dialog so far, one compact row per turn, newest first. */
export function Timeline({ dialog }: { dialog: DialogView }) {
  const rows = timelineRows(dialog).reverse();
  return (
    <section class="timeline" aria-label="Dialog timeline">
      <table>
        <thead>
          <tr>
            <th>t</th>
            <th>act</th>
            <th>by</th>
            <th>suggestion</th>
            <th>heard</th>
            <th>att.</th>
          </tr>
        </thead>
        <tbody>
          {rows.map((row) => (
            <tr key={row.turn} class={row.current ? "current" : undefined} data-turn={row.turn}>
              <td>{row.turn}</td>
              <td class="tl-act">{row.action ?? (row.current ? "…" : "")}</td>
              <td>{row.who ?? ""}</td>
              <td class={`tl-${row.verdict ?? "none"}`}>
                {row.verdict ?? ""}
                {row.reason ? ` (${row.reason.replace("_", " ")})` : ""}
              </td>
              <td>
                {row.heard ?? ""} {pct(row.heardP)}
              </td>
              <td>{pct(row.attention)}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </section>
  );
}
