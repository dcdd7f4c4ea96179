import { useCallback, useEffect, useMemo, useState } from "preact/hooks";
import type { AnnotationEvent, Counterfactual, ModelVersion, Replay, ReplayTurn, ReviewApi } from "./reviewApi";
import { LineChartView } from "./LineChartView";
import { beliefColumns, beliefSpecs, type Belief } from "./series";
import { newestFirst, versionName } from "./versions";

const TEACHERS = ["polite", "strict", "guessing"];

function observationText(o: Record<string, unknown> | null | undefined): string {
  if (!o) return "";
  const parts: string[] = [];
  const user = o["user_act"];
  if (typeof user === "string") parts.push(user);
  else if (Array.isArray(user)) parts.push(user.map((u: { act: string; p: number }) => `${u.act} ${u.p.toFixed(2)}`).join(" / "));
  if (o["attention"] !== undefined) parts.push(`att ${String(o["attention"])}`);
  for (const k of ["o_more", "o_quest"]) if (o[k] !== undefined) parts.push(`${k} ${JSON.stringify(o[k])}`);
  return parts.join(" · ");
}

/** One dialog turn by turn: belief chart, acts, observations, suggestions, labels, history. */
export function ReplayPage({ client, dialogId }: { client: ReviewApi; dialogId: number }) {
  const [replay, setReplay] = useState<Replay | null>(null);
  const [acts, setActs] = useState<string[]>([]);
  const [versions, setVersions] = useState<ModelVersion[]>([]);
  const [variable, setVariable] = useState("goals");
  const [source, setSource] = useState("");
  const [counterfactual, setCounterfactual] = useState<Counterfactual | null>(null);
  const [notice, setNotice] = useState<string | null>(null);
  const [newTag, setNewTag] = useState("");
  const [note, setNote] = useState("");

  const load = useCallback(() => {
    client.replay(dialogId).then(setReplay, (e: unknown) => setNotice(String(e)));
  }, [client, dialogId]);

  useEffect(() => {
    load();
    client.acts().then(setActs, () => undefined);
    client.versions().then(setVersions, () => undefined);
  }, [client, load]);

  useEffect(() => {
    if (!source) return setCounterfactual(null);
    client.counterfactual(dialogId, source).then(setCounterfactual, (e: unknown) => {
      setCounterfactual(null);
      setNotice(String(e));
    });
  }, [client, dialogId, source]);

  const initial = (replay?.initial_belief ?? {}) as Belief;
  const specs = useMemo(() => beliefSpecs(variable, initial), [variable, replay]);
  const data = useMemo(
    () => (replay ? beliefColumns(initial, replay.turns.map((t) => ({ turn: t.turn, belief: (t.belief ?? null) as Belief | null })), specs) : ([[]] as never)),
    [replay, specs],
  );

  if (!replay) return <p class="loading">{notice ?? "Loading the dialog…"}</p>;
  const updateTurn = (turn: ReplayTurn) => setReplay((r) => r && { ...r, turns: r.turns.map((t) => (t.turn === turn.turn ? turn : t)) });
  const fail = (e: unknown) => setNotice(String(e));
  const suggestedBy = new Map((counterfactual?.turns ?? []).map((c) => [c.turn, c]));

  return (
    <section class="wb-replay" data-dialog={replay.id}>
      <div class="wb-replay-head">
        <h2>
          Dialog #{replay.id} · {replay.robot} · {replay.mode} · {replay.status}
        </h2>
        <span class="muted">
          model {replay.model_version_id === null || replay.model_version_id === undefined ? "–" : versionName(replay.model_version_id, versions)} · {new Date(replay.created_at).toLocaleString()} · {replay.end_reason ?? ""}
        </span>
        <label class="check">
          <input
            type="checkbox"
            checked={replay.excluded}
            data-testid="exclude-dialog"
            onChange={(e) => client.excludeDialog(replay.id, (e.currentTarget as HTMLInputElement).checked).then(setReplay, fail)}
          />{" "}
          excluded from training
        </label>
      </div>
      {notice && (
        <p class="notice" onClick={() => setNotice(null)}>
          {notice}
        </p>
      )}
      <div class="wb-tags">
        {replay.tags.map((t) => (
          <span class="wb-tag" key={t}>
            {t}
            <button type="button" aria-label={`remove tag ${t}`} onClick={() => client.removeTag(replay.id, t).then((tags) => setReplay({ ...replay, tags }), fail)}>
              ×
            </button>
          </span>
        ))}
        <form
          onSubmit={(e) => {
            e.preventDefault();
            if (newTag.trim()) client.addTag(replay.id, newTag.trim()).then((tags) => (setReplay({ ...replay, tags }), setNewTag("")), fail);
          }}
        >
          <input placeholder="add tag (e.g. gt:passive)" value={newTag} onInput={(e) => setNewTag((e.currentTarget as HTMLInputElement).value)} />
        </form>
      </div>
      <div class="wb-chart-controls">
        <label>
          Belief
          <select value={variable} onChange={(e) => setVariable((e.currentTarget as HTMLSelectElement).value)}>
            <option value="goals">goals P(true)</option>
            {Object.keys(initial).map((v) => (
              <option key={v}>{v}</option>
            ))}
          </select>
        </label>
        <label>
          Counterfactual
          <select value={source} data-testid="counterfactual" onChange={(e) => setSource((e.currentTarget as HTMLSelectElement).value)}>
            <option value="">none</option>
            {newestFirst(versions.filter((v) => v.has_policy)).map((v) => (
              <option key={v.id} value={`model:${v.id}`}>
                model {versionName(v.id, versions)}
              </option>
            ))}
            {TEACHERS.map((t) => (
              <option key={t} value={`teacher:${t}`}>
                teacher {t}
              </option>
            ))}
          </select>
        </label>
      </div>
      <LineChartView name="belief" data={data} series={specs.map((s) => s.label)} xLabel="turn" yRange={[0, 1]} />
      <table class="wb-table wb-turns">
        <thead>
          <tr>
            <th>turn</th><th>act (who)</th><th>observation</th><th>suggestion</th><th>decide ms</th><th>label</th><th>excl.</th>
            {counterfactual && <th>{counterfactual.source}</th>}
            <th />
          </tr>
        </thead>
        <tbody>
          {replay.turns.map((t) => (
            <TurnRow key={t.turn} dialogId={replay.id} turn={t} acts={acts} client={client} onChange={updateTurn} onError={fail} counterfactual={counterfactual ? (suggestedBy.get(t.turn)?.action ?? "–") : null} />
          ))}
        </tbody>
      </table>
      <div class="wb-notes">
        <h3>Notes</h3>
        <ul>
          {replay.notes.map((n) => (
            <li key={n.id}>
              {n.turn !== null && n.turn !== undefined && <strong>turn {n.turn}: </strong>}
              {n.body} <span class="muted">— {n.author}, {new Date(n.created_at).toLocaleString()}</span>
            </li>
          ))}
        </ul>
        <form
          onSubmit={(e) => {
            e.preventDefault();
            if (note.trim()) client.addNote(replay.id, note.trim(), null).then(() => (setNote(""), load()), fail);
          }}
        >
          <input placeholder="add a note" value={note} onInput={(e) => setNote((e.currentTarget as HTMLInputElement).value)} />
          <button type="submit">Add note</button>
        </form>
      </div>
    </section>
  );
}

function TurnRow(props: {
  dialogId: number;
  turn: ReplayTurn;
  acts: string[];
  client: ReviewApi;
  counterfactual: string | null;
  onChange: (t: ReplayTurn) => void;
  onError: (e: unknown) => void;
}) {
  const { dialogId, turn: t, acts, client, onChange, onError } = props;
  const [label, setLabel] = useState(t.label ?? "");
  const [reason, setReason] = useState("");
  const [history, setHistory] = useState<AnnotationEvent[] | null>(null);
  useEffect(() => setLabel(t.label ?? ""), [t.label]);
  const showHistory = () => client.history(dialogId, t.turn).then(setHistory, onError);
  const suggestion = t.suggestion ? `${t.suggestion.action} ${(t.suggestion.confidence * 100).toFixed(0)}%` : "–";
  const columns = props.counterfactual === null ? 8 : 9;
  return (
    <>
      <tr data-turn={t.turn} class={t.excluded ? "excluded" : ""}>
        <td>{t.turn}</td>
        <td>
          <code>{t.act ?? "…"}</code>{" "}
          <span class="muted" data-testid="provenance" title="who decided · the mode in force when decided">
            {t.provenance ?? t.source ?? ""}
            {t.mode ? ` · ${t.mode}` : ""}
          </span>
        </td>
        <td>{observationText(t.observation)}</td>
        <td>{suggestion}</td>
        <td>{t.decision_latency_ms === null || t.decision_latency_ms === undefined ? "" : Math.round(t.decision_latency_ms)}</td>
        <td class="wb-label">
          <select aria-label={`label of turn ${t.turn}`} value={label} onChange={(e) => setLabel((e.currentTarget as HTMLSelectElement).value)}>
            <option value="">(none)</option>
            {acts.map((a) => (
              <option key={a}>{a}</option>
            ))}
          </select>
          {label !== (t.label ?? "") && (
            <>
              <input
                class="wb-reason"
                aria-label={`reason for relabelling turn ${t.turn}`}
                placeholder="why? (optional)"
                maxLength={512}
                value={reason}
                onInput={(e) => setReason((e.currentTarget as HTMLInputElement).value)}
              />
              <button
                type="button"
                onClick={() =>
                  client.relabel(dialogId, t.turn, label || null, reason.trim() || null).then((turn) => {
                    onChange(turn);
                    setReason("");
                    if (history) void showHistory();
                  }, onError)
                }
              >
                Save
              </button>
            </>
          )}
          <span class="muted wb-label-by">{t.label_by ?? ""}</span>
        </td>
        <td>
          <input type="checkbox" aria-label={`exclude turn ${t.turn}`} checked={t.excluded} onChange={(e) => client.excludeTurn(dialogId, t.turn, (e.currentTarget as HTMLInputElement).checked).then(onChange, onError)} />
        </td>
        {props.counterfactual !== null && <td class="wb-cf"><code>{props.counterfactual}</code></td>}
        <td>
          <button type="button" class="link" onClick={() => (history ? setHistory(null) : void showHistory())}>
            history{t.changes ? ` (${t.changes})` : ""}
          </button>
        </td>
      </tr>
      {history && (
        <tr class="wb-history" data-history-turn={t.turn}>
          <td colSpan={columns}>
            {history.length === 0 ? (
              <span class="muted">No changes: the label is the one given while the dialog ran.</span>
            ) : (
              <ol>
                {history.map((h) => (
                  <li key={h.id}>
                    {new Date(h.at).toLocaleString()} · <strong>{h.actor}</strong> changed {h.field}: <code>{JSON.stringify(h.old_value)}</code>
                    {h.old_by ? <span class="muted"> (by {h.old_by})</span> : null} → <code>{JSON.stringify(h.new_value)}</code>
                    {h.reason ? <em> — {h.reason}</em> : null}
                  </li>
                ))}
              </ol>
            )}
          </td>
        </tr>
      )}
    </>
  );
}
