"""The simulated users differ as section 5 specifies, measured over many dialogs."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import load_domain
from ozmimic.learning.lifelong import run_dialog
from ozmimic.policy import get_teacher
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import PROFILES, UserProfile, UserSchedule, make_user

N_DIALOGS = 150


def simulate(kind: str, seed: int = 0) -> tuple[Counter[str], list[int], list[int]]:
    """Counts of true user acts, presentations per dialog, questions per dialog."""
    rng = np.random.default_rng(seed)
    user = make_user(kind, rng)
    tracker = BeliefTracker(DialogModel.from_domain(load_domain("museum")))
    acts: Counter[str] = Counter()
    presented, wanted = [], []

    class Spy(SimulatedEnvironment):
        def observe(self, act: str):  # type: ignore[no-untyped-def]
            assert self.user is not None
            reaction = self.user.respond(act)
            acts[reaction.act] += 1
            return self.recognizer.observe(reaction, act)

    env = Spy(lambda _n: user, Recognizer(rng))
    teacher = get_teacher("polite")
    for n in range(N_DIALOGS):
        run_dialog(env, n + 1, tracker, teacher, None, 1.0, rng)
        presented.append(user.current.presented if hasattr(user, "current") else user.presented)  # type: ignore[union-attr]
        wanted.append(user.current.info_wanted if hasattr(user, "current") else user.info_wanted)  # type: ignore[union-attr]
    return acts, presented, wanted


def test_every_profile_has_at_least_15_behaviour_probabilities() -> None:
    for profile in PROFILES.values():
        assert len(profile.behaviour_probabilities) >= 15


def test_passive_users_ask_no_questions_and_want_little() -> None:
    acts, _, wanted = simulate("passive")
    assert acts["ask_on-topic"] == 0 and acts["ask_off-topic"] == 0
    assert max(wanted) <= 2
    assert acts["silence"] > sum(v for k, v in acts.items() if k != "silence")


def test_interested_users_ask_only_on_topic_and_want_a_lot() -> None:
    acts, _, wanted = simulate("interested")
    assert acts["ask_on-topic"] > 50
    assert acts["ask_off-topic"] == 0
    assert np.mean(wanted) > 5


@pytest.mark.slow
def test_chatters_ask_many_mostly_off_topic_questions() -> None:
    chatter, _, wanted = simulate("chatter")
    interested, _, _ = simulate("interested")
    questions = chatter["ask_on-topic"] + chatter["ask_off-topic"]
    assert chatter["ask_off-topic"] > 0.7 * questions
    assert questions > interested["ask_on-topic"]
    assert 2 <= np.mean(wanted) <= 4


@pytest.mark.slow
def test_users_are_reproducible_from_the_seed() -> None:
    assert simulate("mixture", seed=4) == simulate("mixture", seed=4)
    assert simulate("mixture", seed=4) != simulate("mixture", seed=5)


def test_mixture_draws_all_types() -> None:
    user = make_user("mixture", np.random.default_rng(0))
    seen = set()
    for _ in range(60):
        user.reset()
        seen.add(user.name)
    assert seen == {"interested", "passive", "chatter"}


def test_behaviour_changes_once_fulfilled() -> None:
    rng = np.random.default_rng(0)
    user = make_user("interested", rng)
    before: Counter[str] = Counter()
    after: Counter[str] = Counter()
    for _ in range(300):
        user.reset()
        while not user.fulfilled:  # type: ignore[union-attr]
            before[user.respond("offer_more").act] += 1
            user.respond("present")
        after[user.respond("offer_more").act] += 1
    yes = ("affirm", "request_more")
    assert sum(before[a] for a in yes) > 0.8 * sum(before.values())
    assert sum(after[a] for a in yes) < 0.2 * sum(after.values())


def test_schedule_switches_abruptly() -> None:
    schedule = UserSchedule.with_changes((200, 400))
    assert [schedule.type_at(d) for d in (1, 200, 201, 400, 401, 500)] == [
        "interested",
        "interested",
        "chatter",
        "chatter",
        "passive",
        "passive",
    ]
    users = schedule.users(np.random.default_rng(0))
    assert users(1).name == "interested" and users(450).name == "passive"
    with pytest.raises(ValueError):
        UserSchedule(types=("passive",), starts=(5,))


def test_profiles_validate_probabilities() -> None:
    fields = {k: v for k, v in PROFILES["passive"].__dict__.items()}
    fields["p_follow_up"] = 1.5
    with pytest.raises(ValueError, match="p_follow_up"):
        UserProfile(**fields)
