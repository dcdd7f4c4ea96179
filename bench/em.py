"""EM on the paper's window: 80 simulated dialogs of 20 turns, relative tolerance 1e-6.

The dialogs are sampled from the DBN with parameters unlike the hand-crafted ones
(restless visitors: bored sooner, more questions, vaguer answers to offers); EM
starts from the hand-crafted model, as the retrain job does. Baseline in the same
run: plain EM (no SQUAREM) to the same tolerance. Printed: both times, E-steps and
final log-likelihoods, and last the seconds of `ParameterLearner.fit`
(median of several runs; the fit is deterministic).
"""

from __future__ import annotations

import statistics
import time

from ozmimic.belief import DialogModel, ParameterLearner, log_likelihood
from ozmimic.belief.sampling import sample_dialogs
from ozmimic.domain import load_domain

DIALOGS, TURNS, TOLERANCE, RUNS = 80, 20, 1e-6, 5


def restless_visitors(model: DialogModel) -> DialogModel:
    present, offer_more = 0, 1
    g_more, g_quest, u_more = (model.cpds[n].copy() for n in ("g_more", "g_quest", "u_more"))
    g_more[present] = [[0.95, 0.05], [0.25, 0.75]]
    g_quest[present] = [[0.70, 0.30], [0.05, 0.95]]
    u_more[offer_more] = [[0.30, 0.10, 0.60], [0.25, 0.70, 0.05]]
    return model.with_cpds({"g_more": g_more, "g_quest": g_quest, "u_more": u_more})


def timed_fit(learner: ParameterLearner, dialogs, model) -> tuple[float, float, ParameterLearner]:
    """Median wall and CPU seconds (CPU time shows what a busy machine hides)."""
    wall, cpu = [], []
    for _ in range(RUNS):
        start, start_cpu = time.perf_counter(), time.process_time()
        learner.fit(dialogs, model)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu), learner


def main() -> None:
    model = DialogModel.from_domain(load_domain("museum"))
    truth = restless_visitors(model)
    dialogs = [s.record for s in sample_dialogs(truth, DIALOGS, TURNS, seed=7)]
    fast_seconds, fast_cpu, fast = timed_fit(
        ParameterLearner(max_iter=1000, tol=TOLERANCE), dialogs, model
    )
    plain_seconds, plain_cpu, plain = timed_fit(
        ParameterLearner(max_iter=1000, tol=TOLERANCE, accelerate=False), dialogs, model
    )
    print(f"{DIALOGS} dialogs x {TURNS} turns, relative tolerance {TOLERANCE:g}")
    print(
        f"log-likelihood: hand-crafted {log_likelihood(model, dialogs):.3f}, "
        f"true parameters {log_likelihood(truth, dialogs):.3f}"
    )
    for name, seconds, cpu, learner in (
        ("plain EM", plain_seconds, plain_cpu, plain),
        ("EM + SQUAREM", fast_seconds, fast_cpu, fast),
    ):
        print(
            f"{name:<13} {seconds:7.3f} s (cpu {cpu:6.3f} s) {learner.n_iter_:4d} E-steps, "
            f"log-likelihood {learner.log_likelihood_[-1]:.3f}"
        )
    print(f"speed-up over plain EM: {plain_seconds / fast_seconds:.1f}x")
    print(f"EM seconds (80 dialogs x 20 turns, rel. tol 1e-6): {fast_seconds:.3f}")


if __name__ == "__main__":
    main()
