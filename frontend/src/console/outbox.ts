/**
 * Decisions the wizard made that the service has not yet confirmed. Each one is stored (in
 * localStorage in the browser) before it is sent, with an idempotency key made once at click
 * time, so a decision survives a dropped connection, a server restart and a page reload, and
 * a resend after an unanswered request can never execute it twice (the service deduplicates
 * by the key).
 */

export interface KeyValueStore {
  getItem(key: string): string | null;
  setItem(key: string, value: string): void;
}

export interface DecisionRequest {
  dialogId: string;
  turn: number;
  action: string;
  speechAct: string | null;
  reason: string | null;
  /** The wizard chose the act the suggestion named (stored with provenance "accept"). */
  accept?: boolean;
}

export interface QueuedDecision extends DecisionRequest {
  key: string;
  createdAt: number;
  attempts: number;
}

/** What one attempt to send a decision came to. `offline`: no answer (network down, server
 * restarting, 5xx) — keep it and retry; `rejected`: the service answered no for good. */
export type SendOutcome =
  | { kind: "accepted"; executed: boolean }
  | { kind: "offline"; message: string }
  | { kind: "rejected"; status: number; message: string };

export type SendDecision = (decision: QueuedDecision) => Promise<SendOutcome>;

export interface OutboxListener {
  (event: { key: string; outcome: SendOutcome }): void;
}

export function newIdempotencyKey(): string {
  const c = globalThis.crypto;
  if (c && typeof c.randomUUID === "function") return c.randomUUID();
  // Insecure contexts (plain http on a LAN address) have no randomUUID.
  const bytes = new Uint8Array(16);
  c.getRandomValues(bytes);
  return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

export class MemoryStore implements KeyValueStore {
  private readonly values = new Map<string, string>();
  getItem(key: string): string | null {
    return this.values.get(key) ?? null;
  }
  setItem(key: string, value: string): void {
    this.values.set(key, value);
  }
}

/** A persistent FIFO of decisions, sent one at a time in click order. */
export class DecisionOutbox {
  private queue: QueuedDecision[];
  /** Keys this outbox settled; another tab's save must not bring them back. */
  private readonly settled = new Set<string>();
  /** Keys this outbox has held: if one is gone from our queue, it was settled here. */
  private readonly known = new Set<string>();
  private flushing: Promise<void> | null = null;
  private readonly listeners = new Set<OutboxListener>();

  constructor(
    private readonly store: KeyValueStore,
    private readonly send: SendDecision,
    private readonly storageKey = "ozmimic.outbox.v1",
    private readonly now: () => number = Date.now,
  ) {
    this.queue = this.load();
  }

  /** Decisions not yet confirmed, oldest first. */
  pending(): readonly QueuedDecision[] {
    return this.queue;
  }

  subscribe(listener: OutboxListener): () => void {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  }

  /** Store a new decision, then try to send everything queued. Returns the stored entry. */
  submit(request: DecisionRequest, key: string = newIdempotencyKey()): QueuedDecision {
    const existing = this.queue.find((d) => d.key === key);
    if (existing) return existing;
    const entry: QueuedDecision = { ...request, key, createdAt: this.now(), attempts: 0 };
    this.queue = [...this.queue, entry];
    this.save();
    void this.flush();
    return entry;
  }

  /** Attach a reason to a decision that is still waiting to be sent. */
  amend(key: string, reason: string): boolean {
    const index = this.queue.findIndex((d) => d.key === key);
    if (index < 0) return false;
    this.queue = this.queue.map((d, i) => (i === index ? { ...d, reason } : d));
    this.save();
    return true;
  }

  /**
   * Send queued decisions in order until one finds the service unreachable. Only one flush
   * runs at a time (two reconnect signals must not send the same entry concurrently); a
   * flush requested meanwhile runs after the current one, and its promise waits for both.
   */
  flush(): Promise<void> {
    if (this.flushing) return this.flushing.then(() => this.flush());
    this.flushing = this.drain().finally(() => {
      this.flushing = null;
    });
    return this.flushing;
  }

  private async drain(): Promise<void> {
    for (;;) {
      const head = this.queue[0];
      if (!head) return;
      const attempt = { ...head, attempts: head.attempts + 1 };
      this.replace(attempt);
      let outcome: SendOutcome;
      try {
        outcome = await this.send(attempt);
      } catch (error) {
        outcome = { kind: "offline", message: String(error) };
      }
      if (outcome.kind !== "offline") {
        this.queue = this.queue.filter((d) => d.key !== head.key);
        this.settled.add(head.key);
        this.save();
      }
      this.emit(head.key, outcome);
      if (outcome.kind === "offline") return;
    }
  }

  private replace(entry: QueuedDecision): void {
    this.queue = this.queue.map((d) => (d.key === entry.key ? entry : d));
    this.save();
  }

  private emit(key: string, outcome: SendOutcome): void {
    for (const listener of this.listeners) listener({ key, outcome });
  }

  private load(): QueuedDecision[] {
    const raw = this.store.getItem(this.storageKey);
    if (!raw) return [];
    try {
      const parsed: unknown = JSON.parse(raw);
      return Array.isArray(parsed) ? (parsed as QueuedDecision[]).filter((d) => typeof d?.key === "string") : [];
    } catch {
      return [];
    }
  }

  /** Write our queue, keeping entries another console tab stored meanwhile (one storage
   * per browser): a second tab must not erase this tab's unsent decisions, or vice versa. */
  private save(): void {
    const mine = new Set(this.queue.map((d) => d.key));
    const others = this.load().filter((d) => !mine.has(d.key) && !this.settled.has(d.key) && !this.known.has(d.key));
    for (const d of this.queue) this.known.add(d.key);
    this.store.setItem(this.storageKey, JSON.stringify([...others, ...this.queue]));
  }
}
