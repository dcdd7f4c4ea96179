import type { VersionMetrics } from "./reviewApi";
import { ECE_EXPLAINED, storedCalibration, thetaChoiceOf, thetaName } from "./calibration";
import { ReliabilityChartView } from "./ReliabilityChartView";

/** One version's Table 3: which dialogs were scored, accuracy, the reliability curve and
 * ECE, the θ it acts under, per-act precision/recall and the confusion matrix. */
export function Table3({ metrics, showEvaluatedOn = true }: { metrics: VersionMetrics; showEvaluatedOn?: boolean }) {
  const largest = Math.max(1, ...metrics.confusion_matrix.flat());
  const theta = thetaChoiceOf(metrics.stored);
  const atRetrain = storedCalibration(metrics.stored);
  const calibration = metrics.calibration;
  return (
    <div class="wb-table3" data-version={metrics.model_version_id}>
      {showEvaluatedOn && (
        <p class="wb-evaluated-on" data-testid="evaluated-on">
          Scored on {metrics.evaluated_on}.
        </p>
      )}
      <p class="muted">
        v{metrics.model_version_id}: {metrics.n_turns} labeled turns of {metrics.n_dialogs} dialogs · accuracy <b>{(metrics.accuracy ?? 0).toFixed(3)}</b> · macro F1 {(metrics.macro_f1 ?? 0).toFixed(3)}
      </p>
      {theta && (
        <p class="wb-theta-choice" data-testid="theta-choice">
          Acts under {thetaName(theta.chosen)}.{theta.reason ? ` Why: ${theta.reason}` : ""}
        </p>
      )}
      {calibration ? (
        <>
          <p class="wb-ece" data-testid="ece" title={ECE_EXPLAINED}>
            Calibration: ECE <b>{calibration.ece.toFixed(3)}</b> on {calibration.turns} turns
            {atRetrain && <span class="muted"> (at its retrain: {atRetrain.ece.toFixed(3)} on {atRetrain.turns} held-out turns)</span>}
          </p>
          <ReliabilityChartView bins={calibration.bins} name={`reliability-v${metrics.model_version_id}`} />
        </>
      ) : (
        <p class="muted">No calibration: no labeled turn to measure it on.</p>
      )}
      <table class="wb-table wb-per-act">
        <thead>
          <tr><th>act</th><th>precision</th><th>recall</th><th>support</th></tr>
        </thead>
        <tbody>
          {metrics.labels.map((a) => (
            <tr key={a}>
              <td><code>{a}</code></td>
              <td>{metrics.per_act[a]!.precision.toFixed(2)}</td>
              <td>{metrics.per_act[a]!.recall.toFixed(2)}</td>
              <td>{metrics.per_act[a]!.support}</td>
            </tr>
          ))}
        </tbody>
      </table>
      <table class="wb-confusion" aria-label="confusion matrix (rows: teacher, columns: policy)">
        <thead>
          <tr>
            <th>teacher ↓ policy →</th>
            {metrics.labels.map((a) => <th key={a}>{a}</th>)}
          </tr>
        </thead>
        <tbody>
          {metrics.confusion_matrix.map((row, i) => (
            <tr key={i}>
              <th>{metrics.labels[i]}</th>
              {row.map((n, j) => (
                <td key={j} style={{ background: `rgba(47, 126, 216, ${n / largest})`, color: n / largest > 0.5 ? "#fff" : undefined }}>
                  {n}
                </td>
              ))}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
