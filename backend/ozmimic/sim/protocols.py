"""How the experiment's learner is set up: the paper's protocol, each addition, the service's.

A `Protocol` is everything about *learning* that a row of the experiment can change: the
learning configuration a retrain runs (`LearningConfig`) and the simulation-only additions
(teacher dataset joined, dialogs sampled from θ, boundary queries, relabelling). The world
(users, recogniser, teachers, lifetime, E, H, β) is the `ExperimentConfig`'s and is the
same for every row, so rows differ only in what they name.

- ``paper``: Algorithm 1 as written. D starts empty, π̂₁ = π*, the classifier (the
  paper's linear SVM on φ alone) is trained on the last H dialogs only, each label paired
  with the belief it was given on, θ re-estimated by maximum-likelihood EM.
- one row per addition (`ADDITIONS`), switched on alone: ``teacher_dataset``,
  ``sampled_dialogs``, ``anchored_prior``, ``boundary_queries``, ``nonlinear_learner``,
  ``relabel``, ``derived_features``;
- the same additions layered in that order: ``layered:sampled_dialogs`` is
  ``teacher_dataset`` and ``sampled_dialogs``, …, ``layered:derived_features`` has all of
  them (close to the experiment's former default, which joined all of D_T);
- ``service``: `SERVICE_LEARNING` itself, the configuration the service's retrain runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from ozmimic.learning.config import SERVICE_LEARNING, LearningConfig

# The paper's learner (section 5: "a linear SVM was used") on the paper's φ, labels paired
# with the beliefs they were given on (Algorithm 1: D_i = {(b, π*(b))} of visited
# beliefs), θ by plain EM. `cv` folds only fit the SVM's softmax temperature here (one
# candidate), which never changes an act.
PAPER_LEARNING = LearningConfig(
    candidates=("linear_svm",),
    cv=3,
    group_folds=True,
    derived_features=False,
    calibrate=False,
    pairing="shown",
    learn_model=True,
    em_prior="current",
    em_prior_strength=1.0,
)


@dataclass(frozen=True)
class Protocol:
    """One row of the experiment: its learning configuration and simulation additions.

    - `learning`: what every retraining (the demonstrations' and the lifelong ones) runs.
    - `teacher_dataset`: D_T joins every lifelong training set — without its recorded
      dialogs, which are Fig. 5's ground truth and must stay unseen.
    - `sampled_dialogs`: per lifelong retraining, dialogs sampled from θ_i with the
      teacher acting (section 4, step 3, at every retraining), heard by a recogniser
      that misses speech `sampled_missed_speech` and hears it in silence
      `sampled_false_alarm` of the time (None: the users' rates).
    - `boundary_queries`: the teacher is also asked about beliefs next to its decision
      boundaries around every window turn (`learning.queries`).
    - `relabel`: the teacher relabels every turn on its belief rebuilt under the new θ.
    - `em_anchor`: the centre of an anchored EM prior, ``"hand_crafted"`` (the domain
      file's θ) or ``"base"`` (θ₀, what the service anchors at).
    - `additions`: the names of the `ADDITIONS` switched on, in order.
    """

    name: str
    learning: LearningConfig = PAPER_LEARNING
    teacher_dataset: bool = False
    sampled_dialogs: int = 0
    sampled_missed_speech: float | None = None
    sampled_false_alarm: float | None = None
    boundary_queries: bool = False
    relabel: bool = False
    em_anchor: str = "base"
    additions: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.em_anchor not in ("hand_crafted", "base"):
            raise ValueError(f"em_anchor must be 'hand_crafted' or 'base', not {self.em_anchor!r}")

    @property
    def needs_scripted_teacher(self) -> bool:
        """Whether a retraining asks the teacher anything (a human wizard could not)."""
        return self.sampled_dialogs > 0 or self.boundary_queries or self.relabel

    def demonstration_key(self) -> tuple[object, ...]:
        """What the demonstrations (steps 1–8) depend on: rows with the same key share them."""
        learning = self.learning
        anchor = self.em_anchor if learning.em_prior == "anchored" else None
        return (learning, self.relabel, anchor)


@dataclass(frozen=True)
class Addition:
    """One way a row departs from the paper's protocol, and what it costs."""

    name: str
    summary: str
    human: str  # could a human wizard have given the labels it uses?
    apply: Callable[[Protocol], Protocol] = field(repr=False, compare=False)


def _learning(protocol: Protocol, **changes: object) -> Protocol:
    return replace(protocol, learning=replace(protocol.learning, **changes))  # type: ignore[arg-type]


ADDITIONS: tuple[Addition, ...] = (
    Addition(
        "teacher_dataset",
        "D_T (the demonstrations' sampled dialogs; its 21 recorded dialogs are Fig. 5's "
        "ground truth and stay out) joins every lifelong training set",
        "yes: labelled once, in the demonstrations",
        lambda p: replace(p, teacher_dataset=True),
    ),
    Addition(
        "sampled_dialogs",
        "80 dialogs sampled from θ_i with the teacher acting join each retraining's "
        "training set (their recogniser misses speech 25% and hears it in silence 15%)",
        "no: a teacher drives 80 simulated dialogs at every retraining",
        lambda p: replace(
            p, sampled_dialogs=80, sampled_missed_speech=0.25, sampled_false_alarm=0.15
        ),
    ),
    Addition(
        "anchored_prior",
        "θ is the MAP estimate under a Dirichlet prior of 10 pseudo-counts per CPD row "
        "centred on the hand-crafted θ",
        "yes: no labels",
        lambda p: replace(
            _learning(p, em_prior="anchored", em_prior_strength=10.0), em_anchor="hand_crafted"
        ),
    ),
    Addition(
        "boundary_queries",
        "the teacher is asked about beliefs next to its decision boundaries around every "
        "window turn (learning.queries)",
        "no: a scripted teacher answers synthetic beliefs",
        lambda p: replace(p, boundary_queries=True),
    ),
    Addition(
        "nonlinear_learner",
        "the classifier is chosen between a linear SVM and a random forest by cross-validation",
        "yes: no labels",
        lambda p: _learning(p, candidates=("linear_svm", "random_forest")),
    ),
    Addition(
        "relabel",
        "at every retraining each window turn is relabelled by the teacher on its belief "
        "rebuilt under the new θ",
        "no: every window turn is labelled again at every retraining",
        lambda p: replace(p, relabel=True),
    ),
    Addition(
        "derived_features",
        "φ is extended by each block's confidence and the previous act's summary group "
        "(policy.features)",
        "yes: no labels",
        lambda p: _learning(p, derived_features=True),
    ),
)
ADDITION_NAMES = tuple(a.name for a in ADDITIONS)
LAYERED = "layered:"

PAPER = Protocol("paper")
SERVICE = Protocol("service", learning=SERVICE_LEARNING, em_anchor="base")


def with_additions(names: tuple[str, ...], name: str | None = None) -> Protocol:
    """The paper's protocol with `names` switched on (in the given order)."""
    protocol = PAPER
    for addition_name in names:
        protocol = addition_named(addition_name).apply(protocol)
    return replace(protocol, name=name or "+".join(names) or "paper", additions=names)


def layered(last: str) -> Protocol:
    """``layered:<last>``: every addition in the stated order up to and including `last`."""
    k = ADDITION_NAMES.index(addition_named(last).name) + 1
    return with_additions(ADDITION_NAMES[:k], name=f"{LAYERED}{last}")


def addition_named(name: str) -> Addition:
    for addition in ADDITIONS:
        if addition.name == name:
            return addition
    raise ValueError(f"unknown addition {name!r}; choose from {', '.join(ADDITION_NAMES)}")


def _all_protocols() -> dict[str, Protocol]:
    rows: dict[str, Protocol] = {"paper": PAPER}
    for name in ADDITION_NAMES:  # each alone
        rows[name] = with_additions((name,))
    for name in ADDITION_NAMES[1:]:  # layered in the stated order (the first is alone)
        row = layered(name)
        rows[row.name] = row
    rows["service"] = SERVICE
    return rows


PROTOCOLS: dict[str, Protocol] = _all_protocols()
ABLATIONS: tuple[str, ...] = tuple(n for n in PROTOCOLS if n != "paper")


def protocol_named(name: str) -> Protocol:
    """A row by name: ``paper``, ``service``, an addition, ``layered:<addition>``, or
    additions joined by ``+``."""
    if name in PROTOCOLS:
        return PROTOCOLS[name]
    if name.startswith(LAYERED):
        return layered(name.removeprefix(LAYERED))
    return with_additions(tuple(name.split("+")))


def human_could_label(protocol: Protocol) -> str:
    """Whether a human wizard could have given every label the row trains on."""
    if protocol.name == "service":
        return "yes"
    blocked = [
        a.name for a in ADDITIONS if a.name in protocol.additions and a.human.startswith("no")
    ]
    return "no (" + ", ".join(blocked) + ")" if blocked else "yes"
