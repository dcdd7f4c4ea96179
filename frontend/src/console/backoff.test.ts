import { describe, expect, it } from "vitest";
import { reconnectDelay } from "./backoff";

describe("reconnectDelay", () => {
  it("grows exponentially and stops at the cap", () => {
    const delays = [0, 1, 2, 3, 10, 20].map((a) => reconnectDelay(a, 100, 2000));
    expect(delays).toEqual([100, 200, 400, 800, 2000, 2000]);
  });
  it("jitters within ±25 %", () => {
    expect(reconnectDelay(2, 100, 2000, () => 0)).toBe(300);
    expect(reconnectDelay(2, 100, 2000, () => 1)).toBe(500);
  });
});
