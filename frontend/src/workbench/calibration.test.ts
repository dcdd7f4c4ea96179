import { describe, expect, it } from "vitest";
import { pointRadius, reliabilityColumns, storedCalibration, thetaChoiceOf, thetaName } from "./calibration";

const bin = (confidence: number, accuracy: number, turns: number) => ({ low: Math.floor(confidence * 10) / 10, high: Math.floor(confidence * 10) / 10 + 0.1, confidence, accuracy, turns });

describe("the reliability curve", () => {
  it("puts each bin at its mean confidence and the diagonal through 0 and 1", () => {
    const { data, turns } = reliabilityColumns([bin(0.55, 0.5, 4), bin(0.93, 1, 20)]);
    expect(data[0]).toEqual([0, 0.55, 0.93, 1]);
    expect(data[1]).toEqual([null, 0.5, 1, null]);
    expect(data[2]).toEqual([0, 0.55, 0.93, 1]);
    expect(turns).toEqual([null, 4, 20, null]);
  });
  it("keeps x strictly increasing when a bin sits at confidence 1", () => {
    const { data, turns } = reliabilityColumns([bin(1, 0.9, 10)]);
    expect(data[0]).toEqual([0, 1]);
    expect(data[1]).toEqual([null, 0.9]);
    expect(turns).toEqual([null, 10]);
  });
  it("draws nothing but the diagonal without bins", () => {
    expect(reliabilityColumns([]).data).toEqual([[0, 1], [null, null], [0, 1]]);
  });
  it("sizes points by area, the largest bin 12 px", () => {
    expect(pointRadius(100, 100)).toBe(12);
    expect(pointRadius(25, 100)).toBeCloseTo(3 + 4.5);
    expect(pointRadius(0, 100)).toBe(3);
    expect(pointRadius(5, 0)).toBe(3);
  });
});

describe("stored retrain facts", () => {
  it("reads the θ choice when a retrain recorded one", () => {
    const stored = { theta_choice: { chosen: "kept", reason: "EM's θ agrees less", kept_accuracy: 0.9, em_accuracy: 0.8 } };
    expect(thetaChoiceOf(stored)).toEqual({ chosen: "kept", reason: "EM's θ agrees less", kept_accuracy: 0.9, em_accuracy: 0.8 });
    expect(thetaChoiceOf({ theta_choice: { chosen: "em", kept_accuracy: null } })).toEqual({ chosen: "em", reason: "", kept_accuracy: null, em_accuracy: null });
    expect(thetaChoiceOf({})).toBeNull();
    expect(thetaChoiceOf({ theta_choice: "em" })).toBeNull();
    expect(thetaName("em")).toBe("EM's new θ");
  });
  it("reads the held-out ECE measured at the retrain", () => {
    expect(storedCalibration({ held_out_calibration: { ece: 0.04, turns: 30, bins: [] } })).toEqual({ ece: 0.04, turns: 30 });
    expect(storedCalibration({ held_out_calibration: null })).toBeNull();
  });
});
