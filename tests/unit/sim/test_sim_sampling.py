"""Dialogs sampled from θ (section 4, step 3) and the recogniser they are heard through."""

from __future__ import annotations

import numpy as np
import pytest

from ozmimic.belief import DialogModel
from ozmimic.domain import load_domain
from ozmimic.policy import get_teacher
from ozmimic.sim.demonstrations import sample_teacher_dialogs
from ozmimic.sim.model_sampler import ModelEnvironment


@pytest.fixture(scope="module")
def model() -> DialogModel:
    return DialogModel.from_domain(load_domain("museum"))


def missed(dialogs) -> float:
    """Share of turns heard as a missed utterance ({"silence": 0.7, <act>: 0.3})."""
    turns = [ev.user_act for d in dialogs for ev in d.evidence]
    lists = [u for u in turns if isinstance(u, dict)]
    return float(np.mean([u.get("silence") == 0.7 and len(u) == 2 for u in lists]))


def test_recognizer_options_change_the_sampled_hearing(model) -> None:
    teacher = get_teacher("polite")
    plain = sample_teacher_dialogs(teacher, model, np.random.default_rng(5), 60)
    noisy = sample_teacher_dialogs(
        teacher,
        model,
        np.random.default_rng(5),
        60,
        recognizer_options={"missed_speech": 0.6, "silence_false_alarm": 0.3},
    )
    assert missed(noisy) > missed(plain) + 0.1
    # the teacher still labels every turn, so the sampled dialogs stay training data
    assert all(label is not None for d in noisy for label in d.labels)


def test_sampling_is_seeded(model) -> None:
    teacher = get_teacher("polite")
    options = {"missed_speech": 0.25}
    a = sample_teacher_dialogs(
        teacher, model, np.random.default_rng(3), 10, recognizer_options=options
    )
    b = sample_teacher_dialogs(
        teacher, model, np.random.default_rng(3), 10, recognizer_options=options
    )
    assert [d.acts for d in a] == [d.acts for d in b]
    assert [d.evidence for d in a] == [d.evidence for d in b]


def test_mumble_rate_is_a_probability(model) -> None:
    with pytest.raises(ValueError, match="mumble"):
        ModelEnvironment(model, np.random.default_rng(0), mumble=1.5)
