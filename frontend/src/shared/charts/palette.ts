/** The colours of the frontend's uPlot charts. */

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
