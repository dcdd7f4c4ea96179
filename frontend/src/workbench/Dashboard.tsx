import { useEffect, useMemo, useState } from "preact/hooks";
import type { AccuracyHistory, Agreement, ImportResult, InterventionHistory, ModelVersion, ParameterHistory, ReviewApi, VersionMetrics } from "./reviewApi";
import { KAPPA_FORMULA, kappaSummary, kappaUndefinedBecause } from "./agreement";
import { LineChartView } from "./LineChartView";
import { versionColumns } from "./series";
import { CompareCard } from "./CompareCard";
import { Table3 } from "./Table3";
import { VersionPicker } from "./VersionPicker";
import { versionName } from "./versions";

const LEARNED = ["g_more", "g_quest", "u_more", "u_quest"];

/** The robot's lifetime: Table 3, Fig. 4, Fig. 5, the intervention rate; agreement; export. */
export function Dashboard({ client }: { client: ReviewApi }) {
  const [versions, setVersions] = useState<ModelVersion[]>([]);
  const [notice, setNotice] = useState<string | null>(null);
  const fail = (e: unknown) => setNotice(String(e));
  useEffect(() => {
    client.versions().then(setVersions, fail);
  }, [client]);
  const trained = versions.filter((v) => v.has_policy);
  return (
    <section class="wb-dashboard">
      {notice && (
        <p class="notice" onClick={() => setNotice(null)}>
          {notice}
        </p>
      )}
      <div class="wb-grid">
        <MetricsCard client={client} trained={trained} onError={fail} />
        <CompareCard client={client} trained={trained} />
        <ParametersCard client={client} versions={versions} onError={fail} />
        <AccuracyCard client={client} versions={versions} onError={fail} />
        <InterventionsCard client={client} onError={fail} />
        <AgreementCard client={client} onError={fail} />
        <TransferCard client={client} onError={fail} />
      </div>
    </section>
  );
}

type CardProps = { client: ReviewApi; onError: (e: unknown) => void };

/** Under a version chart: the versions it shows, by id, the active one marked. */
function VersionsShown({ ids, versions }: { ids: number[]; versions: ModelVersion[] }) {
  return (
    <p class="muted wb-versions-shown">
      versions (x axis, by id): {ids.length ? ids.map((id) => versionName(id, versions)).join(", ") : "none"}
    </p>
  );
}

function MetricsCard({ client, trained, onError }: CardProps & { trained: ModelVersion[] }) {
  const [version, setVersion] = useState<number | null>(null);
  const [tag, setTag] = useState("");
  const [metrics, setMetrics] = useState<VersionMetrics | null>(null);
  useEffect(() => {
    if (version === null && trained.length) setVersion(trained[trained.length - 1]!.id);
  }, [trained, version]);
  useEffect(() => {
    if (version !== null) client.versionMetrics(version, tag || null).then(setMetrics, (e: unknown) => (setMetrics(null), onError(e)));
  }, [client, version, tag]);
  return (
    <article class="wb-card" data-card="metrics">
      <h2>Policy per dialog act (Table 3)</h2>
      <div class="wb-controls">
        <label>
          Version
          <VersionPicker versions={trained} value={version === null ? "" : String(version)} testId="metrics-version" onChange={(v) => setVersion(Number(v))} />
        </label>
        <label>Tag <input value={tag} placeholder="all ended dialogs" onChange={(e) => setTag((e.currentTarget as HTMLInputElement).value)} /></label>
      </div>
      {trained.length === 0 && <p class="muted">No trained version yet: retrain first.</p>}
      {metrics && <Table3 metrics={metrics} />}
    </article>
  );
}

function ParametersCard({ client, versions, onError }: CardProps & { versions: ModelVersion[] }) {
  const [variable, setVariable] = useState("g_more");
  const [history, setHistory] = useState<ParameterHistory | null>(null);
  const [state, setState] = useState("true");
  useEffect(() => {
    client.parameters(variable).then(setHistory, onError);
  }, [client, variable]);
  const states = useMemo(() => [...new Set((history?.series ?? []).map((s) => /=(\S+?) \|/.exec(s.name)?.[1] ?? ""))], [history]);
  useEffect(() => {
    if (states.length && !states.includes(state)) setState(states[states.length - 1]!);
  }, [states]);
  const shown = (history?.series ?? []).filter((s) => s.name.startsWith(`P(${variable}=${state} |`));
  return (
    <article class="wb-card" data-card="parameters">
      <h2>Learned model parameters over versions (Fig. 4)</h2>
      <div class="wb-controls">
        <select value={variable} onChange={(e) => setVariable((e.currentTarget as HTMLSelectElement).value)}>
          {LEARNED.map((v) => <option key={v}>{v}</option>)}
        </select>
        <select value={state} onChange={(e) => setState((e.currentTarget as HTMLSelectElement).value)}>
          {states.map((s) => <option key={s}>{s}</option>)}
        </select>
      </div>
      {history && (
        <>
          <LineChartView name="parameters" xLabel="model version" versionTicks={history.versions} yRange={[0, 1]} series={shown.map((s) => s.name.replace(`P(${variable}=${state} | `, "").replace(/\)$/, ""))} data={versionColumns(history.versions, shown)} />
          <VersionsShown ids={history.versions} versions={versions} />
        </>
      )}
    </article>
  );
}

function AccuracyCard({ client, versions, onError }: CardProps & { versions: ModelVersion[] }) {
  const [subsets, setSubsets] = useState("");
  const [history, setHistory] = useState<AccuracyHistory | null>(null);
  useEffect(() => {
    client.tags().then((tags) => setSubsets(tags.filter((t) => t.startsWith("gt:")).join(", ")), onError);
  }, [client]);
  useEffect(() => {
    const list = subsets.split(",").map((s) => s.trim()).filter(Boolean);
    if (list.length) client.accuracy(list).then(setHistory, onError);
    else setHistory(null);
  }, [client, subsets]);
  return (
    <article class="wb-card" data-card="accuracy">
      <h2>Accuracy on ground-truth subsets (Fig. 5)</h2>
      <label>Subsets (tags) <input value={subsets} size={40} onChange={(e) => setSubsets((e.currentTarget as HTMLInputElement).value)} /></label>
      {history ? (
        <>
          <LineChartView name="accuracy" xLabel="trained model version" versionTicks={history.versions} yRange={[0, 1]} series={history.subsets.map((s) => `${s.subset} (${s.n_dialogs})`)} data={versionColumns(history.versions, history.subsets.map((s) => ({ values: s.accuracy })))} />
          <VersionsShown ids={history.versions} versions={versions} />
        </>
      ) : (
        <p class="muted">Tag dialogs gt:&lt;name&gt; to define ground-truth subsets.</p>
      )}
    </article>
  );
}

function InterventionsCard({ client, onError }: CardProps) {
  const [bucket, setBucket] = useState(20);
  const [history, setHistory] = useState<InterventionHistory | null>(null);
  useEffect(() => {
    client.interventions(bucket).then(setHistory, onError);
  }, [client, bucket]);
  const points = history?.points ?? [];
  return (
    <article class="wb-card" data-card="interventions">
      <h2>Wizard interventions (overrides per suggested turn)</h2>
      <label>Dialogs per point <input type="number" min={1} value={bucket} onChange={(e) => setBucket(Math.max(1, Number((e.currentTarget as HTMLInputElement).value)))} /></label>
      <LineChartView name="interventions" xLabel="last dialog of the block" yRange={[0, 1]} series={["override rate"]} data={[points.map((p) => p.last_dialog_id), points.map((p) => p.rate ?? null)]} />
    </article>
  );
}

function AgreementCard({ client, onError }: CardProps) {
  const [reviewers, setReviewers] = useState<string[]>([]);
  const [a, setA] = useState("");
  const [b, setB] = useState("");
  const [result, setResult] = useState<Agreement | null>(null);
  useEffect(() => {
    client.reviewers().then(setReviewers, onError);
  }, [client]);
  return (
    <article class="wb-card" data-card="agreement">
      <h2>Reviewer agreement (Cohen's κ)</h2>
      <datalist id="wb-reviewers">{reviewers.map((r) => <option key={r} value={r} />)}</datalist>
      <form class="wb-controls" onSubmit={(e) => (e.preventDefault(), client.agreement(a, b).then(setResult, onError))}>
        <input list="wb-reviewers" placeholder="reviewer A (e.g. wizard:…)" value={a} onInput={(e) => setA((e.currentTarget as HTMLInputElement).value)} />
        <input list="wb-reviewers" placeholder="reviewer B" value={b} onInput={(e) => setB((e.currentTarget as HTMLInputElement).value)} />
        <button type="submit">Compare</button>
      </form>
      {result && (
        <>
          <p data-testid="kappa" title={KAPPA_FORMULA}>
            {kappaSummary(result)}
          </p>
          {kappaUndefinedBecause(result) && (
            <p class="muted" data-testid="kappa-why">
              {kappaUndefinedBecause(result)}
            </p>
          )}
        </>
      )}
    </article>
  );
}

function TransferCard({ client, onError }: CardProps) {
  const [result, setResult] = useState<ImportResult | null>(null);
  const upload = (kind: "jsonl" | "woz-csv") => (e: Event) => {
    const file = (e.currentTarget as HTMLInputElement).files?.[0];
    if (file) client.importFile(kind, file).then(setResult, onError);
  };
  return (
    <article class="wb-card" data-card="transfer">
      <h2>Export and import</h2>
      <ul class="wb-links">
        <li><a href={client.exportUrl("dialogs.jsonl")}>All dialogs (JSONL, lossless)</a></li>
        <li><a href={client.exportUrl("turns.csv")}>All turns (CSV, belief flattened)</a></li>
        <li>Active model: <a href={client.modelUrl("active", "bif")}>BIF</a> · <a href={client.modelUrl("active", "json")}>JSON</a></li>
      </ul>
      <label>Import JSONL from another instance <input type="file" accept=".jsonl,.ndjson" onChange={upload("jsonl")} /></label>
      <label>Import WoZ log CSV (dialog, turn, act, user_act, attention, …) <input type="file" accept=".csv" onChange={upload("woz-csv")} /></label>
      {result && <p>Imported {result.dialogs} dialogs ({result.turns} turns){result.skipped.length ? `; skipped: ${result.skipped.join("; ")}` : ""}.</p>}
    </article>
  );
}
