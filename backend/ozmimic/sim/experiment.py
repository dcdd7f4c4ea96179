"""The paper's evaluation (section 5): demonstrations, then Algorithm 1 over a lifetime.

For each teacher: record and learn from demonstrations (π*, θ_0), build the ground-truth
subsets, then run the lifelong loop twice — *static* (θ_0 kept) and *dynamic* (θ
re-learned by EM from the last H dialogs) — while the users change abruptly.

Ground truth (Fig. 5). The teacher's demonstration dialogs with each user type form one
subset (7 dialogs each, as in the paper). Their labels are the teacher's decisions on
the beliefs a wizard would have *with that user type's own dynamics*: θ_k, learned by
EM from many teacher dialogs with user type k. An effective policy (θ_i, π̂_i) is scored
by filtering the subset's dialogs with θ_i and comparing π̂_i's acts with those labels,
so it scores well when it acts as the teacher would if it knew the current users.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import load_domain
from ozmimic.learning.dataset import LabeledDialog, build_dataset, with_posteriors
from ozmimic.learning.evaluation import cross_validated_metrics
from ozmimic.learning.lifelong import (
    BetaSchedule,
    Iteration,
    LifelongConfig,
    run_dialog,
    run_lifelong,
)
from ozmimic.learning.retrain import RetrainConfig, RetrainResult, learn_model
from ozmimic.policy import ImitationPolicy, get_teacher
from ozmimic.sim.demonstrations import DemonstrationConfig, demonstrate, sample_teacher_dialogs
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import UserSchedule, make_user

TEACHER_NAMES = ("polite", "strict", "guessing")
VARIANTS = ("static", "dynamic")

# The model parameters Fig. 4 follows: (label, CPD variable, index into the CPD).
# Indices are (summary act a, parent state, state); see domains/museum.toml.
FIG4_PARAMETERS: tuple[tuple[str, str, tuple[str, str, str]], ...] = (
    ("P(g_more'=true | present, g_more=true)", "g_more", ("present", "true", "true")),
    ("P(g_quest'=true | present, g_quest=false)", "g_quest", ("present", "false", "true")),
    (
        "P(u_quest=onTopic | offer_questions, g_quest=true)",
        "u_quest",
        ("offer_questions", "true", "onTopic"),
    ),
    (
        "P(u_quest=offTopic | offer_questions, g_quest=true)",
        "u_quest",
        ("offer_questions", "true", "offTopic"),
    ),
    ("P(u_more=more | offer_more, g_more=true)", "u_more", ("offer_more", "true", "more")),
)


@dataclass
class ExperimentConfig:
    """Section 5's settings (the defaults are the paper's)."""

    teachers: tuple[str, ...] = TEACHER_NAMES
    variants: tuple[str, ...] = VARIANTS
    n_dialogs: int = 500
    dialogs_per_iteration: int = 20  # E
    horizon: int = 80  # H
    beta_initial: float = 1.0  # β_1
    beta_schedule: str = "until_full"
    user_types: tuple[str, ...] = ("interested", "chatter", "passive")
    changes: tuple[int, ...] = (200, 400)  # the type switches after these dialogs
    table_dialogs: tuple[int, ...] = (1, 100, 300, 500)
    demo_dialogs_per_user: int = 7
    demo_sampled_per_round: int = 40
    demo_rounds: int = 3
    oracle_dialogs: int = 80
    candidates: tuple[str, ...] = ("linear_svm", "random_forest")
    # Folds of the cross-validation that chooses among `candidates` at each lifelong
    # retraining. Two suffice: D_T, the sampled dialogs and the queries (~80% of the
    # rows) train every fold, so each fold's fit costs nearly a full fit, and the choice
    # is between two very different models (the forest won 148 of 150 with three folds).
    selection_folds: int = 2
    sampled_dialogs: int = 80  # per retraining, from θ_i, for the classifier only
    # The recogniser of those sampled dialogs misses speech and hears speech in silence
    # ~5x as often as the users' (None: the users' rates), so the classifier sees the
    # beliefs of uncertain hearing, where the teacher's repair rule lives, often enough.
    sampled_missed_speech: float | None = 0.25
    sampled_false_alarm: float | None = 0.15
    keep_teacher_dataset: bool = True  # D_T joins the classifier's training data
    # The teacher also answers next to its decision boundaries around each window turn
    # (learning.queries); the queries train the classifier only.
    teacher_queries: bool = True
    table_folds: int = 10
    recognizer_mode: str = "nbest"
    max_turns: int = 30
    em_max_iter: int = 30
    # EM's prior: Dirichlet pseudo-counts, `em_prior_strength` per CPD row, centred on the
    # domain file's hand-crafted θ ("hand_crafted") or on θ_0 ("base").
    em_prior: str = "anchored"
    em_prior_strength: float = 10.0
    em_anchor: str = "hand_crafted"
    seed: int = 0
    n_jobs: int = 2

    def schedule(self) -> UserSchedule:
        return UserSchedule.with_changes(self.changes, self.user_types)

    def retrain_config(self, learn: bool) -> RetrainConfig:
        return RetrainConfig(
            learn_model=learn,
            em_max_iter=self.em_max_iter,
            em_prior=self.em_prior,
            em_prior_strength=self.em_prior_strength,
            em_anchor=(
                DialogModel.from_domain(load_domain("museum"))
                if self.em_anchor == "hand_crafted"
                else None
            ),
            cv=self.selection_folds,
            random_state=self.seed,
            candidates=self.candidates,
        )


def _cpd_value(model: DialogModel, variable: str, index: tuple[str, str, str]) -> float:
    domain = model.domain
    var = domain.variables[variable]
    act_states = domain.variables["a"].states
    parent = var.parents[1].removeprefix("prev.")
    parent_states = domain.variables[parent].states
    a, p, s = index
    cpd = model.cpds[variable]
    return float(cpd[act_states.index(a), parent_states.index(p), var.states.index(s)])


def model_parameters(model: DialogModel) -> dict[str, float]:
    """The Fig. 4 parameters of a model."""
    return {label: _cpd_value(model, var, idx) for label, var, idx in FIG4_PARAMETERS}


# --- phase 1: demonstrations and ground truth (one per teacher) ---------------------------
def prepare_teacher(teacher_name: str, config: ExperimentConfig) -> dict[str, Any]:
    """Demonstrations (π*, θ_0), the oracle models θ_k and the labeled ground truth."""
    started, cpu_started = time.perf_counter(), time.process_time()
    domain = load_domain("museum")
    teacher = get_teacher(teacher_name, domain)
    rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 1])
    hand = DialogModel.from_domain(domain)
    demo_retrain = config.retrain_config(learn=True)
    # The demonstrations stop once the classifier's cross-validated score is good; that
    # estimate keeps the policy's own folds (two folds score lower: more rounds, a
    # larger D_T, and dearer fits in every retraining after).
    demo_retrain.cv = RetrainConfig().cv
    demo_retrain.relabel = teacher
    demos = demonstrate(
        teacher,
        hand,
        rng,
        DemonstrationConfig(
            user_types=tuple(dict.fromkeys(config.user_types)),
            dialogs_per_user=config.demo_dialogs_per_user,
            sampled_per_round=config.demo_sampled_per_round,
            max_rounds=config.demo_rounds,
            max_turns=config.max_turns,
            retrain=demo_retrain,
        ),
        recognizer_mode=config.recognizer_mode,
    )
    theta0 = demos.model
    assert demos.result.dataset is not None
    teacher_table = cross_validated_metrics(
        demos.result.policy,
        demos.result.dataset.X,
        demos.result.dataset.y,
        folds=config.table_folds,
        random_state=config.seed,
        groups=demos.result.dataset.dialog_index,
    )
    # Oracle dynamics per user type: EM on many teacher dialogs with that type alone.
    tracker0 = BeliefTracker(theta0)
    recognizer = Recognizer(rng, mode=config.recognizer_mode)
    ground_truth: dict[str, list[LabeledDialog]] = {}
    oracle: dict[str, dict[str, Any]] = {}
    for kind in dict.fromkeys(config.user_types):
        user = make_user(kind, rng)
        env = SimulatedEnvironment(lambda _n, u=user: u, recognizer)  # type: ignore[misc]
        runs = [
            run_dialog(env, i + 1, tracker0, teacher, None, 1.0, rng, max_turns=config.max_turns)
            for i in range(config.oracle_dialogs)
        ]
        theta_k, _ = learn_model([r.dialog for r in runs], hand, demo_retrain)
        oracle[kind] = theta_k.to_dict()
        tracker_k = BeliefTracker(theta_k)
        subset = []
        for dialog in (d for d in demos.recorded if d.user_type == kind):
            posts = tracker_k.filter(list(dialog.acts), list(dialog.evidence))
            labels: list[str | None] = [teacher.decide(p, p.act) for p in posts[:-1]]
            subset.append(
                LabeledDialog(list(dialog.acts), list(dialog.evidence), labels, user_type=kind)
            )
        ground_truth[kind] = subset
    return {
        "teacher": teacher_name,
        "theta0": theta0.to_dict(),
        "pi_star": demos.result.policy.to_dict(),
        "demo_metrics": {k: v for k, v in demos.result.metrics.items() if k != "cv"},
        "demo_rounds": demos.rounds,
        "teacher_table": teacher_table,
        "oracle": oracle,
        "oracle_parameters": {
            k: model_parameters(DialogModel.from_dict(v, domain)) for k, v in oracle.items()
        },
        "ground_truth": ground_truth,
        "teacher_dataset": demos.dataset,
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu_started,
    }


# --- phase 2: one lifelong run (teacher × variant) ----------------------------------------
def ground_truth_accuracy(
    policy: ImitationPolicy, model: DialogModel, ground_truth: dict[str, list[LabeledDialog]]
) -> dict[str, float]:
    """Accuracy of the effective policy (θ_i, π̂_i) on each ground-truth subset."""
    tracker = BeliefTracker(model)
    result = {}
    for kind, dialogs in ground_truth.items():
        data = build_dataset(tracker, dialogs)
        result[kind] = (
            float(np.mean(policy.predict(data.X) == data.y)) if len(data) else float("nan")
        )
    return result


def _train_only_rows(
    result: RetrainResult,
) -> tuple[NDArray[np.float64], NDArray[np.str_], NDArray[np.int64]]:
    """The rows a retraining trained on besides the window's turns, and their origins."""
    assert result.dataset is not None
    parts = [result.extra_dataset, result.queries]
    X = np.vstack([result.dataset.X[:0], *(p.X for p in parts if p is not None)])
    y = np.concatenate([result.dataset.y[:0], *(p.y for p in parts if p is not None)])
    origin = [np.zeros(0, dtype=np.int64)]
    if result.extra_dataset is not None:
        origin.append(np.full(len(result.extra_dataset), -1, dtype=np.int64))
    if result.queries is not None:
        origin.append(result.queries.origin)
    return X, y, np.concatenate(origin)


def run_variant(prep: dict[str, Any], variant: str, config: ExperimentConfig) -> dict[str, Any]:
    """Algorithm 1 for one teacher and one variant; every number Fig. 4/5 and Table 3 need."""
    from threadpoolctl import threadpool_limits

    started, cpu_started = time.perf_counter(), time.process_time()
    domain = load_domain("museum")
    teacher_name = prep["teacher"]
    teacher = get_teacher(teacher_name, domain)
    theta0 = DialogModel.from_dict(prep["theta0"], domain)
    pi_star = ImitationPolicy.from_dict(prep["pi_star"])
    ground_truth = prep["ground_truth"]
    # The same users and recogniser noise for both variants of a teacher.
    rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 2])
    env = SimulatedEnvironment(
        config.schedule().users(rng), Recognizer(rng, config.recognizer_mode)
    )
    retrain_config = config.retrain_config(learn=variant == "dynamic")
    retrain_config.relabel = teacher
    retrain_config.teacher_queries = config.teacher_queries
    teacher_dataset: list[LabeledDialog] = (
        prep["teacher_dataset"] if config.keep_teacher_dataset else []
    )
    if not retrain_config.learn_model:
        # θ stays θ_0: filter D_T and the ground truth once, not at every retraining.
        tracker0 = BeliefTracker(theta0)
        teacher_dataset = with_posteriors(tracker0, teacher_dataset)
        ground_truth = {k: with_posteriors(tracker0, v) for k, v in ground_truth.items()}
    if config.sampled_dialogs or teacher_dataset:
        sampling_rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 3])
        sampled_options = {
            k: v
            for k, v in (
                ("missed_speech", config.sampled_missed_speech),
                ("silence_false_alarm", config.sampled_false_alarm),
            )
            if v is not None
        }

        def augment(model: DialogModel) -> list[LabeledDialog]:
            # D_T (re-filtered with θ_i and relabelled by `relabel`) keeps every act the
            # teacher demonstrated in the training set, as DAgger keeps the expert's
            # dialogs; fresh dialogs sampled from θ_i cover the current users' states.
            sampled = sample_teacher_dialogs(
                teacher,
                model,
                sampling_rng,
                config.sampled_dialogs,
                config.max_turns,
                config.recognizer_mode,
                sampled_options,
            )
            return [*teacher_dataset, *sampled]

        retrain_config.augment = augment
    lifelong = LifelongConfig(
        n_dialogs=config.n_dialogs,
        dialogs_per_iteration=config.dialogs_per_iteration,
        horizon=config.horizon,
        beta=BetaSchedule(kind=config.beta_schedule, initial=config.beta_initial),
        retrain=retrain_config,
        max_turns=config.max_turns,
    )
    timeline: list[dict[str, Any]] = [
        {
            "dialog": 0,
            "parameters": model_parameters(theta0),
            "ground_truth_accuracy": ground_truth_accuracy(pi_star, theta0, ground_truth),
        }
    ]
    tables: dict[int, Any] = {}

    def on_iteration(it: Iteration) -> None:
        result = it.result
        timeline.append(
            {
                "dialog": it.dialogs_done,
                "beta": it.beta,
                "teacher_fraction": it.teacher_fraction,
                "user_types": sorted({t for t in it.user_types if t}),
                "parameters": model_parameters(result.model),
                "ground_truth_accuracy": ground_truth_accuracy(
                    result.policy, result.model, ground_truth
                ),
                "estimator": result.policy.estimator_,
                "n_teacher_queries": result.metrics["n_teacher_queries"],
                "cv_accuracy": result.metrics.get("accuracy"),
                "timings": result.metrics["timings"],
            }
        )
        if it.dialogs_done in config.table_dialogs and result.dataset is not None:
            extra_X, extra_y, extra_origin = _train_only_rows(result)
            tables[it.dialogs_done] = cross_validated_metrics(
                result.policy,
                result.dataset.X,
                result.dataset.y,
                folds=config.table_folds,
                random_state=config.seed,
                extra=(extra_X, extra_y),
                groups=result.dataset.dialog_index,
                extra_origin=extra_origin,
            )

    with threadpool_limits(1):
        run_lifelong(env, teacher, theta0, pi_star, lifelong, rng, on_iteration=on_iteration)
    if 1 in config.table_dialogs:
        tables[1] = prep["teacher_table"]
    return {
        "teacher": teacher_name,
        "variant": variant,
        "timeline": timeline,
        "tables": {str(k): v for k, v in sorted(tables.items())},
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu_started,
    }


# --- the whole experiment ------------------------------------------------------------------
@dataclass
class ExperimentResult:
    """Everything the report plots or tables, plus the settings."""

    config: ExperimentConfig
    preparations: dict[str, dict[str, Any]]
    runs: list[dict[str, Any]]
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def settings(self) -> dict[str, Any]:
        return asdict(self.config)


ProgressCallback = Callable[[str], None]


Job = tuple[Callable[..., dict[str, Any]], tuple[Any, ...]]


def _single_threaded(fn: Callable[..., dict[str, Any]], *args: Any) -> dict[str, Any]:
    from threadpoolctl import threadpool_limits

    # One job per core: BLAS/OpenMP threads would only contend with the other jobs.
    with threadpool_limits(1):
        return fn(*args)


def _run_jobs(
    jobs: Sequence[Job], follow_up: Callable[[dict[str, Any]], Sequence[Job]], n_jobs: int
) -> Iterator[dict[str, Any]]:
    """Every job's result as it finishes; the jobs `follow_up(result)` names start as soon
    as that result is in (a teacher's lifelong runs need only its own demonstrations, so
    no core waits for the slowest teacher's)."""
    if n_jobs == 1:
        queue = deque(jobs)
        while queue:
            fn, args = queue.popleft()
            result = fn(*args)
            queue.extend(follow_up(result))
            yield result
        return
    from joblib.externals.loky import get_reusable_executor

    executor = get_reusable_executor(max_workers=n_jobs)
    pending = {executor.submit(_single_threaded, fn, *args) for fn, args in jobs}
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in done:
            result = future.result()
            pending |= {
                executor.submit(_single_threaded, fn, *args) for fn, args in follow_up(result)
            }
            yield result


def run_experiment(
    config: ExperimentConfig | None = None, progress: ProgressCallback | None = None
) -> ExperimentResult:
    """Phase 1 (per teacher), each teacher's phase 2 (per variant) as soon as its phase 1
    is done, on `n_jobs` processes.

    `progress` is called with a short description after each finished job.
    """
    config = config or ExperimentConfig()
    started = time.perf_counter()
    preparations: dict[str, dict[str, Any]] = {}
    runs: list[dict[str, Any]] = []
    # The dynamic variant runs EM at every retraining and takes longest: start it first,
    # so that the shorter runs fill the cores at the end.
    variants = sorted(config.variants, key=lambda v: v != "dynamic")

    def follow_up(result: dict[str, Any]) -> list[Job]:
        if "variant" in result:
            return []
        return [(run_variant, (result, v, config)) for v in variants]

    first: list[Job] = [(prepare_teacher, (t, config)) for t in config.teachers]
    for result in _run_jobs(first, follow_up, config.n_jobs):
        if "variant" in result:
            runs.append(result)
            description = f"lifelong: {result['teacher']} {result['variant']}"
        else:
            preparations[result["teacher"]] = result
            description = f"demonstrations: {result['teacher']}"
        if progress:
            progress(description)
    order = {
        (t, v): i
        for i, (t, v) in enumerate((t, v) for t in config.teachers for v in config.variants)
    }
    runs.sort(key=lambda r: order[(r["teacher"], r["variant"])])
    return ExperimentResult(
        config=config, preparations=preparations, runs=runs, seconds=time.perf_counter() - started
    )


def n_jobs_total(config: ExperimentConfig) -> int:
    """How many progress steps `run_experiment` reports."""
    return len(config.teachers) * (1 + len(config.variants))
