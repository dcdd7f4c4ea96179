import { describe, expect, it } from "vitest";
import { seriesStyles } from "./palette";

describe("series styles", () => {
  it("gives every series a look of its own, however many there are", () => {
    for (const n of [1, 8, 9, 28, 60]) {
      const styles = seriesStyles(n);
      expect(new Set(styles.map((s) => s.stroke)).size).toBe(n);
    }
    expect(seriesStyles(3)[0]?.stroke).toBe("#2f7ed8");
    expect(seriesStyles(28)[0]).toEqual({ stroke: "#2f7ed8" });
  });
});
