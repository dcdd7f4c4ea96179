/**
 * The live event stream (SSE) with a visible connection state and automatic reconnect.
 * On any stream error we close the EventSource and open a new one after a short backoff
 * (the browser's own retry is slow and stops on a 5xx). Every (re)open calls `onOpen`, where
 * the console reloads what it may have missed and flushes its queued decisions.
 */
import { reconnectDelay } from "./backoff";
import { WIRE_EVENT_TYPES } from "./adapt";

export type ConnectionState = "connecting" | "online" | "offline";

/** The service names no SSE `event:` (onmessage gets all); listening by type as well keeps
 * the console working with a server that does. */
export const STREAM_EVENT_TYPES = WIRE_EVENT_TYPES;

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
    // While reconnecting after a loss the badge stays "offline" until the stream is back.
    if (this.attempt === 0) this.options.onState("connecting");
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
      // Take over from the browser's own slow retry: a restart should be noticed at once
      // and the stream back within a second of the server.
      source.close();
      this.source = null;
      this.options.onState("offline");
      this.scheduleReopen();
    };
  }

  private scheduleReopen(): void {
    if (this.stopped || this.timer) return;
    const delay = reconnectDelay(this.attempt++, 250, 2000, Math.random);
    this.timer = setTimeout(() => {
      this.timer = null;
      this.open();
    }, delay);
  }
}
