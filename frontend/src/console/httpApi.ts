/**
 * The ConsoleApi over the shared HTTP client (session cookie, CSRF header): the console's
 * calls, their answers adapted to the console's view types.
 */
import { ApiError, fail, messageOf, type ApiClient } from "../shared/api/client";
import { adaptDialog, adaptDomain, adaptPending, adaptSummary, adaptUnlabeled } from "./adapt";
import type { ConsoleApi, DemoUserType, DemoVisitor, Me } from "./api";
import type { QueuedDecision, SendOutcome } from "./outbox";
import type { Mode } from "./types";

export function createConsoleApi(client: ApiClient): ConsoleApi {
  return {
    async me(): Promise<Me | null> {
      const { data, response } = await client.GET("/api/v1/auth/me");
      if (response.status === 401) return null;
      if (!data) throw new ApiError(response.status, `HTTP ${response.status}`);
      return { name: data.name, role: data.role };
    },

    async login(username, password) {
      const { data, error, response } = await client.POST("/api/v1/auth/login", { body: { username, password } });
      if (!data) fail(error, response);
      return { name: data.user.name, role: data.user.role };
    },

    async logout() {
      await client.POST("/api/v1/auth/logout");
    },

    async domain() {
      const { data, error, response } = await client.GET("/api/v1/domain");
      if (!data) fail(error, response);
      return adaptDomain(data);
    },

    async listDialogs() {
      const { data, error, response } = await client.GET("/api/v1/dialogs", { params: { query: { status: "open" } } });
      if (!data) fail(error, response);
      return data.map(adaptSummary);
    },

    async getDialog(id) {
      const { data, error, response } = await client.GET("/api/v1/dialogs/{dialog_id}", {
        params: { path: { dialog_id: Number(id) } },
      });
      if (!data) fail(error, response);
      return adaptDialog(data);
    },

    async sendDecision(d: QueuedDecision): Promise<SendOutcome> {
      try {
        const { data, error, response } = await client.POST("/api/v1/dialogs/{dialog_id}/decisions", {
          params: { path: { dialog_id: Number(d.dialogId) }, header: { "Idempotency-Key": d.key } },
          body: { turn: d.turn, action: d.action, speech_act: d.speechAct, accept: d.accept === true },
        });
        if (data) return { kind: "accepted", executed: data.executed };
        // 5xx and gateway errors are a server that is going down or restarting: retry.
        if (response.status >= 500 || response.status === 429) {
          return { kind: "offline", message: messageOf(error, response.status) };
        }
        return { kind: "rejected", status: response.status, message: messageOf(error, response.status) };
      } catch (e) {
        return { kind: "offline", message: String(e) };
      }
    },

    async labelTurn(dialogId, turn, action, reason) {
      const { error, response } = await client.PUT("/api/v1/dialogs/{dialog_id}/turns/{turn}/label", {
        params: { path: { dialog_id: Number(dialogId), turn } },
        body: { label: action, reason },
      });
      if (!response.ok) fail(error, response);
    },

    async setMode(dialogId: string, mode: Mode, beta: number | null) {
      const { error, response } = await client.PATCH("/api/v1/dialogs/{dialog_id}", {
        params: { path: { dialog_id: Number(dialogId) } },
        body: mode === "dagger" ? { mode, beta } : { mode },
      });
      if (!response.ok) fail(error, response);
    },

    async holdProposal(dialogId, turn) {
      const { data, error, response } = await client.POST("/api/v1/dialogs/{dialog_id}/hold", {
        params: { path: { dialog_id: Number(dialogId) } },
        body: { turn },
      });
      if (!data) fail(error, response);
      return data.pending ? adaptPending(data.pending.turn, data.pending) : null;
    },

    async unlabeledTurns(dialogId) {
      const { data, error, response } = await client.GET("/api/v1/dialogs/unlabeled", {
        params: { query: { dialog_id: Number(dialogId) } },
      });
      if (!data) fail(error, response);
      return data.map(adaptUnlabeled);
    },

    async endDialog(dialogId, reason) {
      const { error, response } = await client.POST("/api/v1/dialogs/{dialog_id}/end", {
        params: { path: { dialog_id: Number(dialogId) } },
        body: { reason },
      });
      if (!response.ok) fail(error, response);
    },

    async stopDemoOf(dialogId) {
      const { data, error, response } = await client.GET("/api/v1/demo/visitors");
      if (!data) fail(error, response);
      const demo = data.find((d) => String(d.dialog_id) === dialogId && (d.status === "running" || d.status === "starting"));
      if (!demo) return false;
      const stopped = await client.DELETE("/api/v1/demo/visitors/{demo_id}", { params: { path: { demo_id: demo.id } } });
      if (!stopped.response.ok) fail(stopped.error, stopped.response);
      return true;
    },

    async startDemoVisitor(userType: DemoUserType): Promise<DemoVisitor> {
      const { data, error, response } = await client.POST("/api/v1/demo/visitors", { body: { user_type: userType } });
      if (!data) fail(error, response);
      // The robot opens its dialog right after the answer; wait for it (a few requests).
      const deadline = Date.now() + 15_000;
      let demo = data;
      while (demo.dialog_id === null || demo.dialog_id === undefined) {
        if (demo.status === "failed") throw new ApiError(503, demo.error ?? "the demo robot failed");
        if (Date.now() > deadline) throw new ApiError(504, "the demo robot did not open a dialog");
        await new Promise((resolve) => setTimeout(resolve, 100));
        const polled = await client.GET("/api/v1/demo/visitors/{demo_id}", { params: { path: { demo_id: data.id } } });
        if (!polled.data) fail(polled.error, polled.response);
        demo = polled.data;
      }
      return { dialogId: String(demo.dialog_id), robot: demo.robot, userType: demo.user_type };
    },

    eventsUrl() {
      return `${client.baseUrl}/api/v1/events`;
    },
  };
}
