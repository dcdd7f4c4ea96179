import { describe, expect, it } from "vitest";
import { DecisionOutbox, MemoryStore, type QueuedDecision, type SendOutcome } from "./outbox";

/** A tiny stand-in for the service's decision endpoint: it deduplicates by idempotency key,
 * can be unreachable, and can lose its answer after having applied a decision. */
class DecisionService {
  online = true;
  loseNextAnswer = false;
  readonly applied: QueuedDecision[] = [];
  readonly seenKeys = new Set<string>();
  calls = 0;

  send = async (d: QueuedDecision): Promise<SendOutcome> => {
    this.calls += 1;
    await Promise.resolve();
    if (!this.online) return { kind: "offline", message: "connection refused" };
    if (!this.seenKeys.has(d.key)) {
      this.seenKeys.add(d.key);
      this.applied.push(d);
    }
    if (this.loseNextAnswer) {
      this.loseNextAnswer = false;
      return { kind: "offline", message: "socket hang up" };
    }
    return { kind: "accepted", executed: true };
  };
}

const request = (turn: number, action = "present") => ({
  dialogId: "d1",
  turn,
  action,
  speechAct: null,
  reason: null,
});

describe("DecisionOutbox", () => {
  it("sends a decision at once when online and forgets it", async () => {
    const service = new DecisionService();
    const outbox = new DecisionOutbox(new MemoryStore(), service.send);
    outbox.submit(request(1));
    await outbox.flush();
    expect(service.applied.map((d) => d.turn)).toEqual([1]);
    expect(outbox.pending()).toHaveLength(0);
  });

  it("keeps decisions made offline and sends each exactly once, in order, on reconnect", async () => {
    const service = new DecisionService();
    service.online = false;
    const outbox = new DecisionOutbox(new MemoryStore(), service.send);
    outbox.submit(request(1, "present"));
    outbox.submit(request(2, "offer_more"));
    await outbox.flush();
    expect(outbox.pending().map((d) => d.action)).toEqual(["present", "offer_more"]);
    expect(service.applied).toHaveLength(0);

    service.online = true;
    // Two reconnect signals at once (stream reopened + timer) must not double-send.
    await Promise.all([outbox.flush(), outbox.flush()]);
    expect(service.applied.map((d) => d.action)).toEqual(["present", "offer_more"]);
    expect(outbox.pending()).toHaveLength(0);
  });

  it("resends with the same key when the answer was lost, so the service applies it once", async () => {
    const service = new DecisionService();
    service.loseNextAnswer = true;
    const outbox = new DecisionOutbox(new MemoryStore(), service.send);
    const entry = outbox.submit(request(3));
    await outbox.flush();
    expect(service.calls).toBe(2);
    expect(service.applied).toHaveLength(1);
    expect(service.applied[0]?.key).toBe(entry.key);
    expect(outbox.pending()).toHaveLength(0);
  });

  it("survives a reload: a new outbox on the same storage still holds the queued decision", async () => {
    const store = new MemoryStore();
    const service = new DecisionService();
    service.online = false;
    const first = new DecisionOutbox(store, service.send);
    const entry = first.submit(request(4, "end"));
    await first.flush();

    service.online = true;
    const second = new DecisionOutbox(store, service.send);
    expect(second.pending().map((d) => d.key)).toEqual([entry.key]);
    await second.flush();
    expect(service.applied.map((d) => [d.key, d.action])).toEqual([[entry.key, "end"]]);
  });

  it("two consoles on one storage keep each other's unsent decisions", async () => {
    const store = new MemoryStore();
    const service = new DecisionService();
    service.online = false;
    const tabA = new DecisionOutbox(store, service.send);
    const tabB = new DecisionOutbox(store, service.send);
    const a = tabA.submit(request(1, "present"));
    const b = tabB.submit({ ...request(1, "end"), dialogId: "d2" });
    await Promise.all([tabA.flush(), tabB.flush()]);
    const stored = (JSON.parse(store.getItem("ozmimic.outbox.v1") ?? "[]") as QueuedDecision[]).map((d) => d.key);
    expect(stored.sort()).toEqual([a.key, b.key].sort());

    service.online = true;
    await tabA.flush();
    const after = (JSON.parse(store.getItem("ozmimic.outbox.v1") ?? "[]") as QueuedDecision[]).map((d) => d.key);
    expect(after).toEqual([b.key]);
  });

  it("drops a decision the service rejects for good and reports why", async () => {
    const outcomes: SendOutcome[] = [];
    const outbox = new DecisionOutbox(new MemoryStore(), async () => ({
      kind: "rejected",
      status: 409,
      message: "turn 2 is current",
    }));
    outbox.subscribe(({ outcome }) => outcomes.push(outcome));
    outbox.submit(request(1));
    await outbox.flush();
    expect(outbox.pending()).toHaveLength(0);
    expect(outcomes).toEqual([{ kind: "rejected", status: 409, message: "turn 2 is current" }]);
  });

  it("treats a thrown error as offline and keeps the decision", async () => {
    const outbox = new DecisionOutbox(new MemoryStore(), async () => {
      throw new TypeError("Failed to fetch");
    });
    outbox.submit(request(1));
    await outbox.flush();
    expect(outbox.pending()).toHaveLength(1);
    expect(outbox.pending()[0]?.attempts).toBeGreaterThanOrEqual(1);
  });

  it("submitting the same key twice stores it once", async () => {
    const service = new DecisionService();
    service.online = false;
    const outbox = new DecisionOutbox(new MemoryStore(), service.send);
    outbox.submit(request(1), "fixed-key");
    outbox.submit(request(1), "fixed-key");
    expect(outbox.pending()).toHaveLength(1);
  });

  it("amends the reason of a queued decision", async () => {
    const service = new DecisionService();
    service.online = false;
    const outbox = new DecisionOutbox(new MemoryStore(), service.send);
    const entry = outbox.submit(request(1, "end"));
    await outbox.flush();
    expect(outbox.amend(entry.key, "wrong_time")).toBe(true);
    service.online = true;
    await outbox.flush();
    expect(service.applied[0]?.reason).toBe("wrong_time");
    expect(outbox.amend("missing", "wrong_act")).toBe(false);
  });
});
