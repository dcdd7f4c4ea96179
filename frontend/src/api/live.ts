/**
 * The live event stream (SSE) with a visible connection state and automatic reconnect.
 * EventSource retries by itself only while the server answers; when it gives up (server
 * down, restart, 5xx) we open a new one after a backoff. Every (re)open calls `onOpen`, where
 * the console reloads what it may have missed and flushes its queued decisions.
 */
import { reconnectDelay } from "../state/backoff";

export type ConnectionState = "connecting" | "online" | "offline";

export const STREAM_EVENT_TYPES = [
  "dialog.opened",
  "observation",
  "suggestion",
  "decision",
  "label",
  "mode",
  "dialog.ended",
  "model.activated",
] as const;

export interface LiveStreamOptions {
  url: string;
  onEvent: (raw: unknown) => void;
  onState: (state: ConnectionState) => void;
  onOpen: () => void;
}

export class LiveStream {
  private source: EventSource | null = null;
  private attempt = 0;
  private timer: ReturnType<typeof setTimeout> | null = null;
  private stopped = false;

  constructor(private readonly options: LiveStreamOptions) {}

  start(): void {
    this.stopped = false;
    this.open();
    window.addEventListener("online", this.reconnectNow);
  }

  stop(): void {
    this.stopped = true;
    window.removeEventListener("online", this.reconnectNow);
    if (this.timer) clearTimeout(this.timer);
    this.source?.close();
    this.source = null;
  }

  /** Reconnect at once (the browser says the network is back, or the user asked). */
  readonly reconnectNow = (): void => {
    if (this.stopped) return;
    if (this.timer) clearTimeout(this.timer);
    this.timer = null;
    this.source?.close();
    this.open();
  };

  private open(): void {
    this.options.onState("connecting");
    const source = new EventSource(this.options.url, { withCredentials: true });
    this.source = source;
    const deliver = (message: MessageEvent<string>): void => {
      try {
        this.options.onEvent(JSON.parse(message.data));
      } catch {
        // A malformed event must not take the console down; the next reload corrects state.
      }
    };
    source.onmessage = deliver;
    for (const type of STREAM_EVENT_TYPES) source.addEventListener(type, deliver as EventListener);
    source.onopen = () => {
      this.attempt = 0;
      this.options.onState("online");
      this.options.onOpen();
    };
    source.onerror = () => {
      if (this.source !== source) return;
      // CONNECTING means the browser is retrying by itself; CLOSED means it gave up.
      this.options.onState(source.readyState === EventSource.CONNECTING ? "connecting" : "offline");
      if (source.readyState === EventSource.CLOSED) this.scheduleReopen();
      else if (this.attempt++ > 2) {
        // Browsers retry at their own slow pace; take over so a restart is noticed quickly.
        source.close();
        this.options.onState("offline");
        this.scheduleReopen();
      }
    };
  }

  private scheduleReopen(): void {
    if (this.stopped || this.timer) return;
    const delay = reconnectDelay(this.attempt++, 250, 4000, Math.random);
    this.timer = setTimeout(() => {
      this.timer = null;
      this.open();
    }, delay);
  }
}
