"""Offline reference figures: what a policy on φ(b) reaches on the same kind of observations.

No server here: the dialogs are simulated in process with the hand-crafted θ (the museum
domain's), the wizard driving every act (so the labels are its decisions on the beliefs
it saw), and the policy is trained exactly as a service retrain trains it
(`ozmimic.learning.retrain` with ``RetrainConfig.from_learning(SERVICE_LEARNING,
learn_model=False)``), then scored on held-out dialogs of the same wizard and visitors.

For the *watcher*, who decides from the visitor's true state, the figure with many
training dialogs estimates the ceiling: the best any policy on these beliefs reaches,
however much it is shown. For a belief wizard it should approach 1.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

import numpy as np
from bench.imitation.visitors import make_visitor, wire_to_evidence_dict
from bench.imitation.wizards import Wizard, get_wizard

OFFLINE_SEED_OFFSET = 7_700_000  # offline dialogs never share a seed with a served dialog


@dataclass(frozen=True)
class CeilingConfig:
    train_dialogs: int = 600
    test_dialogs: int = 200
    demonstrations: int = 60  # the service's number, for the like-for-like offline figure
    max_turns: int = 40

    @classmethod
    def quick(cls) -> CeilingConfig:
        return cls(train_dialogs=60, test_dialogs=30, demonstrations=20)


def simulate(
    wizard: Wizard, population: str, n: int, seed: int, first_index: int, max_turns: int
) -> tuple[list[Any], list[list[str]]]:
    """``n`` dialogs driven by ``wizard`` under the hand-crafted θ (LabeledDialogs), and
    what the wizard's rules said at each turn (for a wizard that slips on purpose)."""
    from ozmimic.belief import BeliefTracker, DialogModel, Evidence
    from ozmimic.domain import load_domain
    from ozmimic.learning.dataset import LabeledDialog

    tracker = BeliefTracker(DialogModel.from_domain(load_domain("museum")))
    dialogs, rules = [], []
    for index in range(first_index, first_index + n):
        visitor = make_visitor(
            population, np.random.default_rng([seed, OFFLINE_SEED_OFFSET, index])
        )
        slips = random.Random(f"offline:{seed}:{index}")
        state = tracker.initial_state()
        posterior = tracker.posterior(state)
        acts: list[str] = []
        evidence: list[Evidence | None] = []
        labels: list[str | None] = []
        said: list[str] = []
        for _ in range(max_turns):
            choice = wizard.choose(posterior.marginals, visitor.truth, slips)
            act = choice.act
            said.append(choice.rule)
            observed = Evidence.from_dict(wire_to_evidence_dict(visitor.react(act)))
            state, posterior = tracker.update(state, act=act, evidence=observed)
            acts.append(act)
            evidence.append(observed)
            labels.append(act)
            if act == "end":
                break
        dialogs.append(LabeledDialog(acts=acts, evidence=evidence, labels=labels))
        rules.append(said)
    return dialogs, rules


def offline_agreement(
    train: list[Any], test: list[Any], test_rules: list[list[str]]
) -> dict[str, Any]:
    """Train as the service does (θ fixed at the hand-crafted one), score on ``test``."""
    from ozmimic.belief import BeliefTracker, DialogModel
    from ozmimic.domain import load_domain
    from ozmimic.learning import SERVICE_LEARNING, RetrainConfig, build_dataset, retrain

    model = DialogModel.from_domain(load_domain("museum"))
    result = retrain(train, model, RetrainConfig.from_learning(SERVICE_LEARNING, learn_model=False))
    held_out = build_dataset(BeliefTracker(model), test)
    predicted = result.policy.predict(held_out.X)
    rules = np.asarray([r for dialog in test_rules for r in dialog], dtype=str)
    return {
        "agreement": float(np.mean(predicted == held_out.y)),
        # Rows follow the dialogs' turns (every turn labelled) unless a dialog was skipped.
        "agreement_rule": (
            float(np.mean(predicted == rules)) if rules.size == predicted.size else None
        ),
        "train_dialogs": len(train),
        "train_turns": int(result.metrics["n_examples"]),
        "test_turns": len(held_out),
        "estimator": result.metrics.get("estimator"),
    }


def offline_reference(
    wizard_name: str, population: str, seed: int, config: CeilingConfig, ceiling: bool = True
) -> dict[str, Any]:
    """Agreement on held-out dialogs after ``demonstrations`` and (``ceiling``) after
    ``train_dialogs``; without ``ceiling`` only the first figure (a fraction of the work)."""
    wizard = get_wizard(wizard_name)
    n_train = config.train_dialogs if ceiling else config.demonstrations
    train, _ = simulate(wizard, population, n_train, seed, 0, config.max_turns)
    test, rules = simulate(
        wizard, population, config.test_dialogs, seed, config.train_dialogs, config.max_turns
    )
    return {
        "wizard": wizard_name,
        "population": population,
        "seed": seed,
        "demonstrations": offline_agreement(train[: config.demonstrations], test, rules),
        "many": offline_agreement(train, test, rules) if ceiling else None,
    }
