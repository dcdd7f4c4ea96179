/**
 * The workbench's calls to /api/v1/review (and the few other endpoints it reads): functions
 * over the frontend's one HTTP client, failing with its ApiError.
 */
import { unwrap as ok, type ApiClient } from "../shared/api/client";
import type { components, paths } from "../shared/api/schema";

export type Schemas = components["schemas"];
export type DialogPage = Schemas["DialogPage"];
export type DialogRow = Schemas["DialogRow"];
export type Replay = Schemas["Replay"];
export type ReplayTurn = Schemas["ReplayTurn"];
export type AnnotationEvent = Schemas["AnnotationEventOut"];
export type Counterfactual = Schemas["Counterfactual"];
export type VersionMetrics = Schemas["VersionMetrics"];
export type VersionComparison = Schemas["VersionComparison"];
export type ParameterHistory = Schemas["ParameterHistory"];
export type AccuracyHistory = Schemas["AccuracyHistory"];
export type InterventionHistory = Schemas["InterventionHistory"];
export type Agreement = Schemas["Agreement"];
export type ModelVersion = Schemas["ModelVersionInfo"];
export type ImportResult = Schemas["ImportResult"];
export type BrowseQuery = NonNullable<paths["/api/v1/review/dialogs"]["get"]["parameters"]["query"]>;

export function createReviewApi(client: ApiClient) {
  const { baseUrl } = client;
  const dialog = (id: number) => ({ path: { dialog_id: id } });
  return {
    exportUrl: (kind: "dialogs.jsonl" | "turns.csv") => `${baseUrl}/api/v1/review/export/${kind}`,
    modelUrl: (version: string, kind: "bif" | "json") => `${baseUrl}/api/v1/review/export/models/${version}.${kind}`,
    async acts(): Promise<string[]> {
      const domain = ok(await client.GET("/api/v1/domain"));
      return domain.system_acts.map((a) => a.name);
    },
    async versions(): Promise<ModelVersion[]> {
      return ok(await client.GET("/api/v1/models"));
    },
    async browse(query: BrowseQuery): Promise<DialogPage> {
      return ok(await client.GET("/api/v1/review/dialogs", { params: { query } }));
    },
    async replay(id: number): Promise<Replay> {
      return ok(await client.GET("/api/v1/review/dialogs/{dialog_id}", { params: dialog(id) }));
    },
    async history(id: number, turn: number | null): Promise<AnnotationEvent[]> {
      const query = turn === null ? {} : { turn };
      return ok(await client.GET("/api/v1/review/dialogs/{dialog_id}/history", { params: { ...dialog(id), query } }));
    },
    async counterfactual(id: number, source: string): Promise<Counterfactual> {
      const [kind, value] = source.split(":");
      const query = kind === "teacher" ? { teacher: value } : { version: Number(value) };
      return ok(await client.GET("/api/v1/review/dialogs/{dialog_id}/counterfactual", { params: { ...dialog(id), query } }));
    },
    async relabel(id: number, turn: number, label: string | null, reason: string | null): Promise<ReplayTurn> {
      return ok(
        await client.PUT("/api/v1/review/dialogs/{dialog_id}/turns/{turn}/label", {
          params: { path: { dialog_id: id, turn } },
          body: { label, reason },
        }),
      );
    },
    async excludeTurn(id: number, turn: number, excluded: boolean): Promise<ReplayTurn> {
      return ok(
        await client.PUT("/api/v1/review/dialogs/{dialog_id}/turns/{turn}/exclusion", {
          params: { path: { dialog_id: id, turn } },
          body: { excluded },
        }),
      );
    },
    async excludeDialog(id: number, excluded: boolean): Promise<Replay> {
      return ok(await client.PUT("/api/v1/review/dialogs/{dialog_id}/exclusion", { params: dialog(id), body: { excluded } }));
    },
    async addTag(id: number, tag: string): Promise<string[]> {
      return ok(await client.POST("/api/v1/review/dialogs/{dialog_id}/tags", { params: dialog(id), body: { tag } }));
    },
    async removeTag(id: number, tag: string): Promise<string[]> {
      return ok(await client.DELETE("/api/v1/review/dialogs/{dialog_id}/tags/{tag}", { params: { path: { dialog_id: id, tag } } }));
    },
    async addNote(id: number, body: string, turn: number | null): Promise<void> {
      ok(await client.POST("/api/v1/review/dialogs/{dialog_id}/notes", { params: dialog(id), body: { body, turn } }));
    },
    async tags(): Promise<string[]> {
      return ok(await client.GET("/api/v1/review/tags")).map((t) => t.tag);
    },
    async reviewers(): Promise<string[]> {
      return ok(await client.GET("/api/v1/review/reviewers")).map((r) => r.reviewer);
    },
    async agreement(a: string, b: string): Promise<Agreement> {
      return ok(await client.GET("/api/v1/review/agreement", { params: { query: { reviewer_a: a, reviewer_b: b } } }));
    },
    async versionMetrics(version: number, tag: string | null): Promise<VersionMetrics> {
      const query = tag ? { tag } : {};
      return ok(await client.GET("/api/v1/review/metrics/versions/{version_id}", { params: { path: { version_id: version }, query } }));
    },
    async compare(a: number, b: number, tag: string | null): Promise<VersionComparison> {
      const query = tag ? { a, b, tag } : { a, b };
      return ok(await client.GET("/api/v1/review/metrics/compare", { params: { query } }));
    },
    async parameters(variable: string): Promise<ParameterHistory> {
      return ok(await client.GET("/api/v1/review/metrics/parameters", { params: { query: { variable: [variable] } } }));
    },
    async accuracy(subsets: string[]): Promise<AccuracyHistory> {
      return ok(await client.GET("/api/v1/review/metrics/accuracy", { params: { query: { subset: subsets } } }));
    },
    async interventions(bucket: number): Promise<InterventionHistory> {
      return ok(await client.GET("/api/v1/review/metrics/interventions", { params: { query: { bucket } } }));
    },
    async importFile(kind: "jsonl" | "woz-csv", file: File): Promise<ImportResult> {
      const path = kind === "jsonl" ? "/api/v1/review/import/jsonl" : "/api/v1/review/import/woz-csv";
      return ok(
        await client.POST(path, {
          body: { file: file as unknown as string },
          bodySerializer: (body: { file: string }) => {
            const form = new FormData();
            form.append("file", body.file as unknown as Blob);
            return form;
          },
        }),
      );
    },
  };
}

export type ReviewApi = ReturnType<typeof createReviewApi>;
