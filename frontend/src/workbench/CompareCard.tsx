import { useEffect, useState } from "preact/hooks";
import type { ModelVersion, ReviewApi, VersionComparison } from "./reviewApi";
import { actDifferences, defaultPair, signed } from "./compare";
import { Table3 } from "./Table3";
import { VersionPicker } from "./VersionPicker";

/** Two versions side by side on the same dialogs: those neither was trained on. */
export function CompareCard({ client, trained }: { client: ReviewApi; trained: ModelVersion[] }) {
  const [pair, setPair] = useState<[number, number] | null>(null);
  const [tag, setTag] = useState("");
  const [result, setResult] = useState<VersionComparison | null>(null);
  const [why, setWhy] = useState<string | null>(null);
  useEffect(() => {
    if (pair === null) setPair(defaultPair(trained.map((v) => v.id)));
  }, [trained, pair]);
  useEffect(() => {
    if (pair === null) return;
    setWhy(null);
    client.compare(pair[0], pair[1], tag || null).then(setResult, (e: unknown) => {
      // Nothing both versions left unseen is an answer, not a failure of the page.
      setResult(null);
      setWhy(String(e instanceof Error ? e.message : e));
    });
  }, [client, pair?.[0], pair?.[1], tag]);
  const choose = (side: 0 | 1) => (value: string) => {
    if (!pair) return;
    const next: [number, number] = [...pair];
    next[side] = Number(value);
    setPair(next);
  };
  const rows = result ? actDifferences(result.a, result.b) : [];
  return (
    <article class="wb-card wb-wide" data-card="compare">
      <h2>Two versions on the same held-out dialogs</h2>
      <div class="wb-controls">
        <label>
          Version A
          <VersionPicker versions={trained} value={pair ? String(pair[0]) : ""} testId="compare-a" onChange={choose(0)} />
        </label>
        <label>
          Version B
          <VersionPicker versions={trained} value={pair ? String(pair[1]) : ""} testId="compare-b" onChange={choose(1)} />
        </label>
        <label>Tag <input value={tag} placeholder="all ended dialogs" onChange={(e) => setTag((e.currentTarget as HTMLInputElement).value)} /></label>
      </div>
      {trained.length < 2 && <p class="muted">Only one trained version: retrain again to compare two.</p>}
      {why && <p class="muted" role="status" data-testid="compare-why">Not compared: {why}</p>}
      {result && (
        <>
          <p class="wb-evaluated-on" data-testid="compare-evaluated-on">
            Both scored on {result.evaluated_on}.
          </p>
          <table class="wb-table wb-act-diff" aria-label="per-act differences (B − A)">
            <thead>
              <tr>
                <th>act</th><th>support</th>
                <th>precision v{result.a.model_version_id}</th><th>precision v{result.b.model_version_id}</th><th>Δ</th>
                <th>recall v{result.a.model_version_id}</th><th>recall v{result.b.model_version_id}</th><th>Δ</th>
              </tr>
            </thead>
            <tbody>
              <tr class="wb-diff-total" data-act="">
                <td>accuracy · ECE</td><td>{result.a.n_turns}</td>
                <td>{(result.a.accuracy ?? 0).toFixed(2)}</td><td>{(result.b.accuracy ?? 0).toFixed(2)}</td>
                <td>{signed((result.b.accuracy ?? 0) - (result.a.accuracy ?? 0))}</td>
                <td>{result.a.calibration?.ece.toFixed(3) ?? "–"}</td><td>{result.b.calibration?.ece.toFixed(3) ?? "–"}</td>
                <td>{result.a.calibration && result.b.calibration ? signed(result.b.calibration.ece - result.a.calibration.ece, 3) : "–"}</td>
              </tr>
              {rows.map((r) => (
                <tr key={r.act} data-act={r.act}>
                  <td><code>{r.act}</code></td><td>{r.support}</td>
                  <td>{r.precision[0]?.toFixed(2) ?? "–"}</td><td>{r.precision[1]?.toFixed(2) ?? "–"}</td><td class={deltaClass(r.precisionDelta)}>{signed(r.precisionDelta)}</td>
                  <td>{r.recall[0]?.toFixed(2) ?? "–"}</td><td>{r.recall[1]?.toFixed(2) ?? "–"}</td><td class={deltaClass(r.recallDelta)}>{signed(r.recallDelta)}</td>
                </tr>
              ))}
            </tbody>
          </table>
          <div class="wb-compare">
            <Table3 metrics={result.a} showEvaluatedOn={false} />
            <Table3 metrics={result.b} showEvaluatedOn={false} />
          </div>
        </>
      )}
    </article>
  );
}

function deltaClass(value: number | null): string {
  if (value === null || Math.abs(value) < 0.005) return "";
  return value > 0 ? "wb-better" : "wb-worse";
}
