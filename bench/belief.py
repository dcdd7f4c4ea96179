"""One belief update on the museum model: the exact filter against pgmpy, same run.

For a fixed random sequence of turns (random dialog acts; n-best user acts, hard
acts or nothing; attention probabilities) every engine computes the same posterior
from the same inputs (the carried joint before the turn, the executed act, the
evidence likelihood): all marginals of the current slice and the joint over the
carried variables. Printed: the median time per update of the filter, of pgmpy's
junction tree (`BeliefPropagation`, the paper's algorithm, rebuilt per update as pgmpy
requires) and of pgmpy's fastest exact path (`VariableElimination`, engine reused;
the faster of two query plans), the largest difference between the posteriors, and
last the ratio of the fastest pgmpy path's median to the filter's.
"""

from __future__ import annotations

import logging
import statistics
import time
import warnings

import numpy as np

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.belief.pgmpy_export import EVIDENCE_NODE, PgmpySliceOracle
from ozmimic.domain import load_domain

TURNS = 150
BP_TURNS = 8
FILTER_REPEATS = 20


def random_turns(domain, n: int, seed: int) -> list[tuple[str, Evidence]]:
    rng = np.random.default_rng(seed)
    users = domain.user_act_names
    turns = []
    for _ in range(n):
        act = domain.system_act_names[rng.integers(len(domain.system_act_names))]
        roll = rng.random()
        if roll < 0.5:
            first, second = rng.choice(len(users), size=2, replace=False)
            p = float(rng.uniform(0.5, 0.95))
            user_act: str | dict[str, float] | None = {users[first]: p, users[second]: 1 - p}
        elif roll < 0.9:
            user_act = users[rng.integers(len(users))]
        else:
            user_act = None
        turns.append((act, Evidence(user_act=user_act, attention=float(rng.random()))))
    return turns


def ve_one_query(oracle: PgmpySliceOracle, prior, summary, lam) -> dict[str, np.ndarray]:
    """Alternative plan: one joint query over the slice, marginalised with numpy."""
    oracle.set_inputs(prior, lam)
    engine = oracle.engine()
    evidence = {oracle.action: summary, EVIDENCE_NODE: "1"}
    factor = engine.query(oracle.queried, evidence=evidence, joint=True, show_progress=False)
    factor.normalize()
    values = np.transpose(factor.values, [factor.variables.index(n) for n in oracle.queried])
    result = {}
    for axis, name in enumerate(oracle.queried):
        others = tuple(i for i in range(values.ndim) if i != axis)
        result[name] = values.sum(axis=others)
    carried_axes = [oracle.queried.index(n) for n in oracle.carried]
    others = tuple(i for i in range(values.ndim) if i not in carried_axes)
    result["carried"] = values.sum(axis=others).ravel()
    return result


def main() -> None:
    logging.getLogger("pgmpy").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore")
    domain = load_domain("museum")
    model = DialogModel.from_domain(domain)
    tracker = BeliefTracker(model)
    turns = random_turns(domain, TURNS, seed=0)

    # the filter, run over the dialog; inputs recorded for the pgmpy engines
    inputs, posteriors, states = [], [], []
    state = tracker.initial_state()
    for act, evidence in turns:
        prior = state.joint
        state, post = tracker.update(state, act, evidence)
        inputs.append((prior, act, evidence, state.likelihood))
        posteriors.append(post)
        states.append(state)
    filter_times = []
    for _ in range(FILTER_REPEATS):
        for prior_state, (act, evidence) in zip(
            [tracker.initial_state(), *states[:-1]], turns, strict=True
        ):
            start = time.perf_counter()
            tracker.update(prior_state, act, evidence)
            filter_times.append(time.perf_counter() - start)

    def difference(result, post, state) -> float:
        worst = float(np.abs(result["carried"] - state.joint).max())
        for name, values in result.items():
            if name != "carried":
                ours = np.array(list(post.marginals[name].values()))
                worst = max(worst, float(np.abs(ours - values).max()))
        return worst

    ve = PgmpySliceOracle(model, "ve")
    plans = {"marginal queries": ve.posterior, "one joint query": lambda *a: ve_one_query(ve, *a)}
    plan_medians, max_diff = {}, 0.0
    for plan, run in plans.items():
        times = []
        for (prior, act, _, lam), post, st in zip(inputs, posteriors, states, strict=True):
            start = time.perf_counter()
            result = run(prior, domain.summary_name_of(act), lam)
            times.append(time.perf_counter() - start)
            max_diff = max(max_diff, difference(result, post, st))
        plan_medians[plan] = statistics.median(times)

    bp = PgmpySliceOracle(model, "bp")
    bp_times = []
    for (prior, act, _, lam), post, st in list(zip(inputs, posteriors, states, strict=True))[
        :BP_TURNS
    ]:
        start = time.perf_counter()
        result = bp.posterior(prior, domain.summary_name_of(act), lam)
        bp_times.append(time.perf_counter() - start)
        max_diff = max(max_diff, difference(result, post, st))

    filter_median = statistics.median(filter_times)
    fastest_plan = min(plan_medians, key=plan_medians.__getitem__)
    print(f"museum model, {TURNS} turns (n-best user acts, attention probabilities)")
    print(f"filter (BeliefTracker.update)            median {filter_median * 1e6:9.1f} µs")
    print(
        f"pgmpy BeliefPropagation ({BP_TURNS} turns)       median "
        f"{statistics.median(bp_times) * 1e3:9.2f} ms"
    )
    for plan, median in plan_medians.items():
        print(f"pgmpy VariableElimination, {plan:<16} median {median * 1e3:9.3f} ms")
    print(f"largest posterior difference filter vs pgmpy: {max_diff:.2e}")
    ratio = plan_medians[fastest_plan] / filter_median
    print(f"speed-up of the filter over pgmpy's fastest exact path ({fastest_plan}): {ratio:.0f}x")


if __name__ == "__main__":
    main()
