"""Every way a run differs from the paper, generated from the run's settings.

`report.md` opens with this list and the README's copy is checked against it by a test,
so neither can go stale: change a setting and the list changes with it. Two kinds of
entry: settings where the run *differs* from what the paper states, and settings the
paper does *not state*, where the run had to choose.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ozmimic.sim.experiment import ExperimentConfig
from ozmimic.sim.protocols import ADDITIONS, PAPER_LEARNING, Protocol
from ozmimic.sim.users import UserProfile

DIFFERS = "differs"
UNSTATED = "not stated in the paper"


@dataclass(frozen=True)
class Deviation:
    """One setting: its area (world, learner, data, prior, evaluation), what the paper
    says, what this run does, and whether that differs or fills a gap."""

    area: str
    setting: str
    paper: str
    ours: str
    kind: str


def _n_behaviour_probabilities() -> int:
    return sum(1 for f in fields(UserProfile) if f.name.startswith("p_"))


def world_deviations(config: ExperimentConfig) -> list[Deviation]:
    """Users, recogniser, teachers, demonstrations, lifetime and evaluation: every row's."""
    c = config
    out = [
        Deviation(
            "world",
            "users",
            "a rule-based simulator, 15 probability distributions per user (values not given)",
            f"ours (`sim/users.py`): {_n_behaviour_probabilities()} behaviour probabilities "
            "per user type plus ranges for the information and questions wanted, our values",
            DIFFERS,
        ),
        Deviation(
            "world",
            "recogniser",
            "observations are recogniser result classes and a binary attention cue "
            "(error rates not given)",
            (
                "n-best lists with confidences and a soft attention cue (`sim/recognizer.py`), "
                "our error rates"
                if c.recognizer_mode == "nbest"
                else "hard result classes, our error rates (`sim/recognizer.py`)"
            ),
            DIFFERS if c.recognizer_mode == "nbest" else UNSTATED,
        ),
        Deviation(
            "world",
            "teachers",
            "three policies demonstrated by a wizard, described in words",
            "scripted rules, each a threshold on one marginal of the belief "
            "(`policy/teachers.py`); their thresholds are ours",
            UNSTATED,
        ),
        Deviation(
            "world",
            "demonstrations",
            "21 dialogs per teacher, 7 per user type; more sampled from the model "
            "'until all desired states are visited'; stop when the classifier 'looks good'",
            f"{c.demo_dialogs_per_user * len(set(c.user_types))} recorded dialogs, "
            f"{c.demo_dialogs_per_user} per user type; {c.demo_sampled_per_round} dialogs "
            f"sampled from θ per round, stop at cross-validated macro-F1 ≥ "
            f"{c.demo_target_score} or after at most {c.demo_rounds} round(s)",
            DIFFERS if c.demo_dialogs_per_user != 7 else UNSTATED,
        ),
    ]
    lifetime = (c.n_dialogs, c.dialogs_per_iteration, c.horizon, c.beta_initial)
    if lifetime != (500, 20, 80, 1.0) or c.beta_schedule != "until_full":
        out.append(
            Deviation(
                "world",
                "lifetime",
                "500 dialogs, E = 20, H = 80, β₁ = 1, decayed to 0 once D holds H dialogs",
                f"{c.n_dialogs} dialogs, E = {c.dialogs_per_iteration}, H = {c.horizon}, "
                f"β₁ = {c.beta_initial} ({c.beta_schedule})",
                DIFFERS,
            )
        )
    out += [
        Deviation(
            "world",
            "user changes",
            "abrupt: interested, then chatter, then passive (Table 3 at dialogs 100, 300, "
            "500); the switch points are not given",
            f"{' → '.join(c.user_types)}, switching after dialogs "
            f"{', '.join(map(str, c.changes)) or '(none)'}",
            DIFFERS if tuple(c.user_types) != ("interested", "chatter", "passive") else UNSTATED,
        ),
        Deviation(
            "world",
            "dialog length",
            "not bounded",
            f"at most {c.max_turns} turns (the end act is executed at the last)",
            UNSTATED,
        ),
        Deviation(
            "world",
            "static variant",
            "a dialog system with the hand-crafted model",
            "the hand-crafted θ throughout"
            if c.static_model == "hand_crafted"
            else "θ₀ from the demonstrations, not the hand-crafted θ",
            UNSTATED if c.static_model == "hand_crafted" else DIFFERS,
        ),
        Deviation(
            "evaluation",
            "Table 3",
            "precision and recall of the effective policies; how they were measured is not given",
            f"{c.table_folds}-fold cross-validation over the window's turns at that dialog "
            "(dialog 1: D_T), stratified by act and grouped by dialog; the chosen "
            "estimator family refitted per fold; rows that are not window turns train "
            "every fold (a query only its turn's folds) and are never scored",
            UNSTATED,
        ),
        Deviation(
            "evaluation",
            "Fig. 5",
            "the teacher dataset's recorded dialogs, split by user type (7 each)",
            f"the {c.demo_dialogs_per_user * len(set(c.user_types))} recorded demonstration "
            f"dialogs ({c.demo_dialogs_per_user} per user type) with their recorded labels, "
            "filtered with each θ_i; no lifelong training set holds one. The labels were "
            "given on beliefs under the hand-crafted θ, which the static variant keeps",
            UNSTATED,
        ),
    ]
    return out


def protocol_deviations(protocol: Protocol) -> list[Deviation]:
    """The learner, data and prior of one row, against the paper's."""
    learning = protocol.learning
    out: list[Deviation] = []
    if tuple(learning.candidates) != ("linear_svm",):
        out.append(
            Deviation(
                "learner",
                "classifier",
                "a linear SVM",
                f"chosen among {', '.join(learning.candidates)} by {learning.cv}-fold "
                f"cross-validation{' grouped by dialog' if learning.group_folds else ''}",
                DIFFERS,
            )
        )
    if "linear_svm" in learning.candidates:
        out.append(
            Deviation(
                "learner",
                "linear SVM",
                "settings not given",
                "one-vs-rest LinearSVC, C = 1, balanced class weights, softmax temperature "
                "fitted on out-of-fold scores (never changes an act)",
                UNSTATED,
            )
        )
    if learning.derived_features:
        out.append(
            Deviation(
                "learner",
                "features",
                "φ = [P(a), P(g), P(h), P(g'), P(u'), P(h'), P(o')]",
                "φ plus each block's confidence and the previous act's summary group",
                DIFFERS,
            )
        )
    if learning.calibrate:
        out.append(
            Deviation(
                "learner",
                "calibration",
                "none stated",
                "every estimator's probabilities temperature-scaled (never changes an act)",
                DIFFERS,
            )
        )
    if protocol.relabel:
        labels = "every window turn relabelled by the teacher on its belief rebuilt under θ_{i+1}"
    elif learning.pairing == "rebuilt":
        labels = "each recorded label paired with its belief rebuilt under θ_{i+1}"
    else:
        labels = ""
    out.append(
        Deviation(
            "data",
            "labels",
            "D_i = {(b, π*(b))}: each visited belief with the teacher's act; whether b is "
            "recomputed when θ changes is not said",
            labels or "each label stays paired with the belief it was given on",
            DIFFERS if labels else UNSTATED,
        )
    )
    data = [a for a in ADDITIONS if a.name in ("teacher_dataset", "sampled_dialogs")]
    for addition in data:
        on = (
            protocol.teacher_dataset
            if addition.name == "teacher_dataset"
            else protocol.sampled_dialogs > 0
        )
        if on:
            summary = addition.summary
            if addition.name == "sampled_dialogs":
                summary = (
                    f"{protocol.sampled_dialogs} dialogs sampled from θ_i with the teacher "
                    "acting join each retraining's training set"
                )
            out.append(
                Deviation(
                    "data",
                    addition.name,
                    "D starts empty and holds the last H dialogs",
                    summary,
                    DIFFERS,
                )
            )
    if protocol.boundary_queries:
        out.append(
            Deviation(
                "data",
                "boundary_queries",
                "the teacher labels the visited beliefs only",
                "the teacher is also asked about beliefs next to its decision boundaries "
                "around every window turn",
                DIFFERS,
            )
        )
    if learning.learn_model:
        if learning.em_prior == "anchored":
            centre = "the hand-crafted θ" if protocol.em_anchor == "hand_crafted" else "θ₀"
            out.append(
                Deviation(
                    "prior",
                    "EM",
                    "maximum-likelihood EM on the last H dialogs",
                    f"MAP-EM under a Dirichlet prior of {learning.em_prior_strength:g} "
                    f"pseudo-counts per CPD row centred on {centre}",
                    DIFFERS,
                )
            )
        else:
            out.append(
                Deviation(
                    "prior",
                    "EM",
                    "maximum-likelihood EM on the last H dialogs",
                    "EM whose M-step adds the current iterate as "
                    f"{learning.em_prior_strength:g} pseudo-count per CPD row (fixed points are "
                    "maximum-likelihood points; a row no dialog visits keeps its value)",
                    UNSTATED,
                )
            )
        out.append(
            Deviation(
                "prior",
                "EM start",
                "not given",
                f"every retraining starts EM from θ₀ (at most {learning.em_max_iter} iterations)",
                UNSTATED,
            )
        )
    if protocol.name == "service":
        out.append(
            Deviation(
                "learner",
                "service gates",
                "none",
                "not modelled here: the service's held-out activation gate and its choice "
                "between the new and the previous θ",
                UNSTATED,
            )
        )
    return out


def deviations(config: ExperimentConfig, protocol: Protocol | None = None) -> list[Deviation]:
    """The world's deviations, then `protocol`'s (default: the run's own)."""
    return world_deviations(config) + protocol_deviations(protocol or config.protocol)


def _row(d: Deviation) -> str:
    return f"| {d.area} | {d.setting} | {d.paper} | {d.ours} | {d.kind} |"


def deviations_markdown(config: ExperimentConfig) -> list[str]:
    """The report's first section: the run's deviations, then what each other row adds."""
    protocol = config.protocol
    lines = [
        "## How this run differs from the paper",
        "",
        f"Generated from this run's settings. Protocol `{protocol.name}`"
        + (
            " (Algorithm 1 as written: D starts empty, π̂₁ = π*, the classifier trained on "
            "the last H dialogs only)."
            if protocol.learning == PAPER_LEARNING
            and not protocol.needs_scripted_teacher
            and not protocol.teacher_dataset
            else "."
        ),
        "",
        "| area | setting | the paper | this run | |",
        "|---|---|---|---|---|",
        *(_row(d) for d in deviations(config)),
        "",
    ]
    base = protocol_deviations(protocol)
    others = config.protocols[1:]
    if others:
        lines += [
            "Ablation rows, and what each changes against this run's protocol:",
            "",
            "| row | changes |",
            "|---|---|",
        ]
        for other in others:
            own = protocol_deviations(other)
            added = [f"{d.setting}: {d.ours}" for d in own if d not in base]
            dropped = [f"{d.setting}: as the paper" for d in base if d not in own]
            text = "; ".join(added + dropped) or "nothing"
            lines.append(f"| `{other.name}` | {text} |")
        lines.append("")
    return lines
