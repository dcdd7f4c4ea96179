"""The paper's evaluation (section 5): demonstrations, then Algorithm 1 over a lifetime.

For each protocol (`sim.protocols`; ``paper`` by default) and teacher: record and learn
from demonstrations (steps 1–8: π*, θ_0), then run Algorithm 1 twice — *static* (the
hand-crafted θ throughout, the paper's "hand-crafted model") and *dynamic* (θ re-learned
by EM from the last H dialogs) — while the users change abruptly.

Ground truth (Fig. 5). The 21 dialogs the teacher recorded with users in the
demonstrations, 7 per user type, with the labels the teacher gave while recording them.
An effective policy (θ_i, π̂_i) filters a subset's dialogs with θ_i and is scored
against those labels. No lifelong training set ever holds one of these dialogs (the
``teacher_dataset`` addition joins D_T without them).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ozmimic.belief import BeliefTracker, DialogModel, Posterior
from ozmimic.domain import load_domain
from ozmimic.learning.config import SimulationOptions
from ozmimic.learning.dataset import (
    LabeledDialog,
    Labeler,
    TeacherDataset,
    build_dataset,
    with_posteriors,
)
from ozmimic.learning.evaluation import cross_validated_metrics
from ozmimic.learning.lifelong import BetaSchedule, Iteration, LifelongConfig, run_lifelong
from ozmimic.learning.retrain import RetrainConfig, RetrainResult, classification_metrics
from ozmimic.policy import ImitationPolicy, get_teacher
from ozmimic.sim.demonstrations import DemonstrationConfig, demonstrate, sample_teacher_dialogs
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.protocols import PAPER, Protocol
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import UserSchedule

TEACHER_NAMES = ("polite", "strict", "guessing")
VARIANTS = ("static", "dynamic")
# Choices (settings, thresholds, what to try) are made looking at these seeds only;
# pass counts are reported on REPORT_SEEDS, which no choice was made on.
TUNING_SEEDS = tuple(range(20))
REPORT_SEEDS = tuple(range(1000, 1020))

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
    """Section 5's world (the defaults are the paper's where it gives them) and the rows.

    `protocols[0]` is the run's protocol, run for every teacher in `teachers`; the others
    are ablation rows, run for `ablation_teachers` (None: `teachers`). `static_model` is
    the static variant's θ: ``"hand_crafted"`` (the paper's) or ``"theta0"`` (the
    demonstrations'). `em_max_iter` overrides the protocols' EM iterations (None: theirs).
    """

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
    demo_target_score: float = 0.95
    table_folds: int = 10
    recognizer_mode: str = "nbest"
    max_turns: int = 30
    static_model: str = "hand_crafted"
    protocols: tuple[Protocol, ...] = (PAPER,)
    ablation_teachers: tuple[str, ...] | None = ("polite",)
    em_max_iter: int | None = None
    seed: int = 0
    n_jobs: int = 2

    def __post_init__(self) -> None:
        if not self.protocols:
            raise ValueError("need at least one protocol")
        names = [p.name for p in self.protocols]
        if len(set(names)) != len(names):
            raise ValueError(f"protocols named twice: {names}")
        if self.static_model not in ("hand_crafted", "theta0"):
            raise ValueError("static_model must be 'hand_crafted' or 'theta0'")

    @property
    def protocol(self) -> Protocol:
        """The run's own protocol (the first row)."""
        return self.protocols[0]

    def teachers_of(self, protocol: Protocol) -> tuple[str, ...]:
        if protocol.name == self.protocols[0].name or self.ablation_teachers is None:
            return self.teachers
        return tuple(t for t in self.ablation_teachers if t in TEACHER_NAMES)

    def schedule(self) -> UserSchedule:
        return UserSchedule.with_changes(self.changes, self.user_types)


class CountingTeacher:
    """A scripted teacher that counts how often a retraining asks it (calls, or rows of a
    batch): the labels a human wizard would have had to give."""

    def __init__(self, teacher: Labeler) -> None:
        self.teacher = teacher
        self.calls = 0

    def decide(self, posterior: Posterior, previous_act: str | None) -> str:
        self.calls += 1
        return self.teacher.decide(posterior, previous_act)

    def decide_features(
        self,
        X: NDArray[np.float64],
        feature_names: Sequence[str],
        previous_acts: Sequence[str | None],
    ) -> list[str]:
        self.calls += len(previous_acts)
        batch = self.teacher.decide_features  # type: ignore[attr-defined]
        return list(batch(X, feature_names, previous_acts))

    def take(self) -> int:
        """The count since the last `take`."""
        calls, self.calls = self.calls, 0
        return calls


def retrain_config(
    protocol: Protocol,
    config: ExperimentConfig,
    learn: bool,
    teacher: Labeler | None = None,
    augment: Callable[[DialogModel], Sequence[LabeledDialog]] | None = None,
) -> RetrainConfig:
    """What one retraining of `protocol` runs: its `LearningConfig` itself, plus the
    simulation additions it names (the `teacher` answers relabels and queries)."""
    learning = protocol.learning
    simulation = SimulationOptions(
        relabel=teacher if protocol.relabel else None,
        augment=augment,
        teacher_queries=protocol.boundary_queries,
    )
    overrides: dict[str, Any] = {"learn_model": learn, "random_state": config.seed}
    if learning.em_prior == "anchored" and protocol.em_anchor == "hand_crafted":
        overrides["em_anchor"] = DialogModel.from_domain(load_domain("museum"))
    if protocol.boundary_queries:
        overrides["query_teacher"] = teacher
    if config.em_max_iter is not None:
        overrides["em_max_iter"] = config.em_max_iter
    return RetrainConfig.from_learning(learning, simulation, **overrides)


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


# --- phase 1: demonstrations and ground truth (one per teacher and learning set-up) -------
def prepare_teacher(
    teacher_name: str, protocol: Protocol, config: ExperimentConfig
) -> dict[str, Any]:
    """Steps 1–8 with `protocol`'s learner (π*, θ_0) and the recorded ground truth."""
    started, cpu_started = time.perf_counter(), time.process_time()
    domain = load_domain("museum")
    teacher = get_teacher(teacher_name, domain)
    rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 1])
    hand = DialogModel.from_domain(domain)
    demos = demonstrate(
        teacher,
        hand,
        rng,
        DemonstrationConfig(
            user_types=tuple(dict.fromkeys(config.user_types)),
            dialogs_per_user=config.demo_dialogs_per_user,
            sampled_per_round=config.demo_sampled_per_round,
            max_rounds=config.demo_rounds,
            target_score=config.demo_target_score,
            max_turns=config.max_turns,
            # The lifelong additions (D_T, sampled dialogs, queries) are not the
            # demonstrations': rows that differ only in them share π* and θ_0.
            retrain=retrain_config(
                replace(protocol, boundary_queries=False), config, learn=True, teacher=teacher
            ),
        ),
        recognizer_mode=config.recognizer_mode,
    )
    assert demos.result.dataset is not None
    teacher_table = cross_validated_metrics(
        demos.result.policy,
        demos.result.dataset.X,
        demos.result.dataset.y,
        folds=config.table_folds,
        random_state=config.seed,
        groups=demos.result.dataset.dialog_index,
    )
    teacher_fit = training_fit(demos.result.policy, demos.result.dataset)
    recorded = {id(d) for d in demos.recorded}
    ground_truth = {
        kind: [d for d in demos.recorded if d.user_type == kind]
        for kind in dict.fromkeys(config.user_types)
    }
    return {
        "teacher": teacher_name,
        "seed": config.seed,
        "demonstration_key": protocol.demonstration_key(),
        "theta0": demos.model.to_dict(),
        "pi_star": demos.result.policy.to_dict(),
        "demo_metrics": {k: v for k, v in demos.result.metrics.items() if k != "cv"},
        "demo_rounds": demos.rounds,
        "teacher_table": teacher_table,
        "teacher_fit": teacher_fit,
        "ground_truth": ground_truth,
        # D_T without the recorded dialogs (Fig. 5's ground truth): what the
        # ``teacher_dataset`` addition may train on.
        "teacher_dataset": [d for d in demos.dataset if id(d) not in recorded],
        "teacher_dataset_dialogs": len(demos.dataset),
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu_started,
    }


# --- phase 2: one lifelong run (protocol × teacher × variant) -----------------------------
def ground_truth_accuracy(
    policy: ImitationPolicy, model: DialogModel, ground_truth: dict[str, list[LabeledDialog]]
) -> dict[str, float]:
    """Accuracy of the effective policy (θ_i, π̂_i) on each ground-truth subset: its
    dialogs filtered with θ_i, scored against the labels recorded with them."""
    tracker = BeliefTracker(model)
    result = {}
    for kind, dialogs in ground_truth.items():
        data = build_dataset(tracker, dialogs)
        result[kind] = (
            float(np.mean(policy.predict(data.X) == data.y)) if len(data) else float("nan")
        )
    return result


def training_fit(policy: ImitationPolicy, dataset: TeacherDataset) -> dict[str, Any]:
    """The policy scored on the window turns it was trained on: how well its learner can
    *fit* the teacher at all (a learner that cannot fit a rule on its own training data
    will not generalise it either)."""
    predicted = policy.predict(dataset.X)
    acts = sorted({str(a) for a in dataset.y})
    metrics = classification_metrics(dataset.y, predicted, acts)
    return {
        "accuracy": metrics["accuracy"],
        "recall": {a: c["recall"] for a, c in metrics["per_act"].items()},
    }


def teacher_agreement(
    teacher: Labeler, model: DialogModel, ground_truth: dict[str, list[LabeledDialog]]
) -> dict[str, float]:
    """Per ground-truth subset, how often the teacher itself, acting on the beliefs θ
    gives its dialogs, agrees with the labels recorded with them: what a policy that
    imitated the teacher perfectly under θ would score in Fig. 5. Below 1 wherever θ
    moves the beliefs across a threshold of the teacher's rules (the labels were given
    on beliefs under the hand-crafted θ)."""
    tracker = BeliefTracker(model)
    result = {}
    for kind, dialogs in ground_truth.items():
        kept = with_posteriors(tracker, dialogs)  # filtered once for both datasets
        recorded = build_dataset(tracker, kept)
        decided = build_dataset(tracker, kept, relabel=teacher)
        result[kind] = float(np.mean(decided.y == recorded.y)) if len(recorded) else float("nan")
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


def run_variant(
    prep: dict[str, Any], protocol: Protocol, variant: str, config: ExperimentConfig
) -> dict[str, Any]:
    """Algorithm 1 for one protocol, teacher and variant; every number Fig. 4/5 and
    Table 3 need, and the teacher labels each retraining used."""
    from threadpoolctl import threadpool_limits

    started, cpu_started = time.perf_counter(), time.process_time()
    domain = load_domain("museum")
    teacher_name = prep["teacher"]
    teacher = get_teacher(teacher_name, domain)
    asked = CountingTeacher(teacher)
    theta0 = DialogModel.from_dict(prep["theta0"], domain)
    learn = variant == "dynamic"
    if learn or config.static_model == "theta0":
        initial_model = theta0
    else:
        initial_model = DialogModel.from_domain(domain)
    pi_star = ImitationPolicy.from_dict(prep["pi_star"])
    ground_truth: dict[str, list[LabeledDialog]] = prep["ground_truth"]
    # The same users and recogniser noise for every protocol and variant of a teacher.
    rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 2])
    env = SimulatedEnvironment(
        config.schedule().users(rng), Recognizer(rng, config.recognizer_mode)
    )
    teacher_dataset: list[LabeledDialog] = (
        prep["teacher_dataset"] if protocol.teacher_dataset else []
    )
    if not learn:
        # θ stays fixed: filter D_T and the ground truth once, not at every retraining.
        tracker0 = BeliefTracker(initial_model)
        teacher_dataset = with_posteriors(tracker0, teacher_dataset)
        ground_truth = {k: with_posteriors(tracker0, v) for k, v in ground_truth.items()}
    augment = None
    if protocol.sampled_dialogs or teacher_dataset:
        sampling_rng = np.random.default_rng([config.seed, TEACHER_NAMES.index(teacher_name), 3])
        sampled_options = {
            k: v
            for k, v in (
                ("missed_speech", protocol.sampled_missed_speech),
                ("silence_false_alarm", protocol.sampled_false_alarm),
            )
            if v is not None
        }

        def augment(model: DialogModel) -> list[LabeledDialog]:
            sampled = sample_teacher_dialogs(
                asked,
                model,
                sampling_rng,
                protocol.sampled_dialogs,
                config.max_turns,
                config.recognizer_mode,
                sampled_options,
            )
            return [*teacher_dataset, *sampled]

    lifelong = LifelongConfig(
        n_dialogs=config.n_dialogs,
        dialogs_per_iteration=config.dialogs_per_iteration,
        horizon=config.horizon,
        beta=BetaSchedule(kind=config.beta_schedule, initial=config.beta_initial),
        retrain=retrain_config(protocol, config, learn, teacher=asked, augment=augment),
        max_turns=config.max_turns,
    )

    def fig5_point(policy: ImitationPolicy, model: DialogModel) -> dict[str, Any]:
        # The ground truth filtered once under θ; both scores reuse those beliefs.
        tracker = BeliefTracker(model)
        kept = {k: with_posteriors(tracker, v) for k, v in ground_truth.items()}
        return {
            "ground_truth_accuracy": ground_truth_accuracy(policy, model, kept),
            "teacher_agreement": teacher_agreement(teacher, model, kept),
        }

    timeline: list[dict[str, Any]] = [
        {
            "dialog": 0,
            "parameters": model_parameters(initial_model),
            **fig5_point(pi_star, initial_model),
        }
    ]
    tables: dict[int, Any] = {}
    fits: dict[int, Any] = {}

    def on_iteration(it: Iteration) -> None:
        result = it.result
        metrics = result.metrics
        timeline.append(
            {
                "dialog": it.dialogs_done,
                "beta": it.beta,
                "teacher_fraction": it.teacher_fraction,
                "dataset_dialogs": it.dataset_dialogs,
                "user_types": sorted({t for t in it.user_types if t}),
                "parameters": model_parameters(result.model),
                **fig5_point(result.policy, result.model),
                "estimator": result.policy.estimator_,
                # The classifier's training rows with a teacher label: the window's turns
                # (one label each, given when the turn was visited, or again by `relabel`)
                # and the rest (D_T, sampled dialogs, queries); and how often this
                # retraining asked the teacher (relabels, sampled dialogs, queries).
                "window_rows": metrics["n_examples"],
                "extra_rows": metrics["n_extra_examples"],
                "n_teacher_queries": metrics["n_teacher_queries"],
                "teacher_calls": asked.take(),
                "cv_accuracy": metrics.get("accuracy"),
                "timings": metrics["timings"],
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
            fits[it.dialogs_done] = training_fit(result.policy, result.dataset)

    with threadpool_limits(1):
        run_lifelong(env, teacher, initial_model, pi_star, lifelong, rng, on_iteration=on_iteration)
    if 1 in config.table_dialogs:
        tables[1] = prep["teacher_table"]
        fits[1] = prep["teacher_fit"]
    return {
        "protocol": protocol.name,
        "teacher": teacher_name,
        "variant": variant,
        "seed": config.seed,
        "timeline": timeline,
        "tables": {str(k): v for k, v in sorted(tables.items())},
        "training_fit": {str(k): v for k, v in sorted(fits.items())},
        "seconds": time.perf_counter() - started,
        "cpu_seconds": time.process_time() - cpu_started,
    }


# --- the whole experiment ------------------------------------------------------------------
@dataclass
class ExperimentResult:
    """Everything the report plots or tables, plus the settings.

    `preparations` is keyed ``"<teacher>/<protocol>"`` by the first protocol that used
    each set of demonstrations (rows with the same learning set-up share them);
    `cpu_seconds` is the CPU time of every job.
    """

    config: ExperimentConfig
    preparations: dict[str, dict[str, Any]]
    runs: list[dict[str, Any]]
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def settings(self) -> dict[str, Any]:
        return asdict(self.config)

    def run(self, teacher: str, variant: str, protocol: str | None = None) -> dict[str, Any] | None:
        """One run (None if it was not run); `protocol` None: the run's own protocol."""
        name = protocol or self.config.protocol.name
        return next(
            (
                r
                for r in self.runs
                if r["protocol"] == name and r["teacher"] == teacher and r["variant"] == variant
            ),
            None,
        )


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


@dataclass
class _Plan:
    """The jobs of one configuration: demonstrations shared by rows with one set-up."""

    config: ExperimentConfig
    demos: list[tuple[str, Protocol]]  # (teacher, first protocol with that set-up)
    runs: dict[tuple[str, tuple[object, ...]], list[tuple[Protocol, str]]]

    @classmethod
    def of(cls, config: ExperimentConfig) -> _Plan:
        demos: list[tuple[str, Protocol]] = []
        runs: dict[tuple[str, tuple[object, ...]], list[tuple[Protocol, str]]] = {}
        # The dynamic variant runs EM at every retraining and takes longest: start it
        # first, so that the shorter runs fill the cores at the end.
        variants = sorted(config.variants, key=lambda v: v != "dynamic")
        for protocol in config.protocols:
            for teacher in config.teachers_of(protocol):
                key = (teacher, protocol.demonstration_key())
                if key not in runs:
                    runs[key] = []
                    demos.append((teacher, protocol))
                runs[key] += [(protocol, v) for v in variants]
        return cls(config, demos, runs)

    def first_jobs(self) -> list[Job]:
        return [(prepare_teacher, (t, p, self.config)) for t, p in self.demos]

    def follow_up(self, prep: dict[str, Any]) -> list[Job]:
        key = (prep["teacher"], prep["demonstration_key"])
        return [(run_variant, (prep, p, v, self.config)) for p, v in self.runs[key]]

    def n_jobs(self) -> int:
        return len(self.demos) + sum(len(r) for r in self.runs.values())


def run_experiments(
    configs: Sequence[ExperimentConfig],
    progress: ProgressCallback | None = None,
    n_jobs: int | None = None,
) -> list[ExperimentResult]:
    """Several configurations (e.g. one per seed) on one pool of `n_jobs` processes
    (None: the first configuration's); results in the order of `configs`."""
    if not configs:
        return []
    started = time.perf_counter()
    plans = [_Plan.of(c) for c in configs]
    by_seed = {c.seed: i for i, c in enumerate(configs)}
    if len(by_seed) != len(configs):
        raise ValueError("run_experiments needs one seed per configuration")
    preparations: list[dict[str, dict[str, Any]]] = [{} for _ in configs]
    runs: list[list[dict[str, Any]]] = [[] for _ in configs]
    cpu = [0.0 for _ in configs]

    def follow_up(result: dict[str, Any]) -> list[Job]:
        if "variant" in result:
            return []
        return plans[by_seed[result["seed"]]].follow_up(result)

    first = [job for plan in plans for job in plan.first_jobs()]
    workers = configs[0].n_jobs if n_jobs is None else n_jobs
    for result in _run_jobs(first, follow_up, workers):
        index = by_seed[result["seed"]]
        cpu[index] += result["cpu_seconds"]
        suffix = f" (seed {result['seed']})" if len(configs) > 1 else ""
        if "variant" in result:
            runs[index].append(result)
            description = f"lifelong: {result['protocol']} {result['teacher']} {result['variant']}"
        else:
            plan = plans[index]
            owner = next(
                p
                for t, p in plan.demos
                if t == result["teacher"] and p.demonstration_key() == result["demonstration_key"]
            )
            preparations[index][f"{result['teacher']}/{owner.name}"] = result
            description = f"demonstrations: {result['teacher']} ({owner.name})"
        if progress:
            progress(description + suffix)
    wall = time.perf_counter() - started
    out = []
    for config, preps, found, seconds in zip(configs, preparations, runs, cpu, strict=True):
        order = {
            (p.name, t, v): i
            for i, (p, t, v) in enumerate(
                (p, t, v)
                for p in config.protocols
                for t in config.teachers_of(p)
                for v in config.variants
            )
        }
        found.sort(key=lambda r: order[(r["protocol"], r["teacher"], r["variant"])])
        out.append(
            ExperimentResult(
                config=config, preparations=preps, runs=found, seconds=wall, cpu_seconds=seconds
            )
        )
    return out


def run_experiment(
    config: ExperimentConfig | None = None, progress: ProgressCallback | None = None
) -> ExperimentResult:
    """Phase 1 (per teacher and learning set-up), each one's phase 2 (per protocol and
    variant) as soon as its phase 1 is done, on `n_jobs` processes.

    `progress` is called with a short description after each finished job.
    """
    return run_experiments([config or ExperimentConfig()], progress)[0]


def n_jobs_total(config: ExperimentConfig) -> int:
    """How many progress steps `run_experiment` reports."""
    return _Plan.of(config).n_jobs()


def with_protocols(config: ExperimentConfig, protocols: Sequence[Protocol]) -> ExperimentConfig:
    """`config` with these rows (the first is the run's own protocol)."""
    return replace(config, protocols=tuple(protocols))
