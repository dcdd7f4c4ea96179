"""The research workbench on a large PostgreSQL database: browse pages and dialog replays.

Builds a fresh database (`alembic upgrade head`) with 100,000 ended dialogs of 15 turns
each (1.5 M turn rows carrying real beliefs, features and suggestions from the museum
model's filter), loaded with COPY. Then, through the real app in-process (routing, token
auth, the session dependency, pydantic), times:

- one filtered page of the dialog browser (`GET /api/v1/review/dialogs`, 50 rows) for a
  mix of filters (robot, mode, tag, user type, has-unlabeled-turns, date) at random
  keyset positions, deep pages included;
- one dialog's replay (`GET /api/v1/review/dialogs/{id}`, 15 turns) of random dialogs;
- as baselines in the same run: an authenticated no-op (`GET /api/v1/auth/me`), the
  bare `SELECT 1` round trip, and the same robot filter paged with OFFSET (the plain
  list endpoint) at the same depths.

Prints p50/p95 of each and, last, the headline: p95 of a page and of a replay (goal:
under 100 ms each) and their ratio to the authenticated no-op.
Set BROWSE_DIALOGS to use fewer dialogs for a quick look.
"""

from __future__ import annotations

import json
import os
import random
import secrets
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import psycopg

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "backend"))

from fastapi.testclient import TestClient
from tests.fixtures.seeding import seed_accounts

from ozmimic.app import create_app
from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.db.migrate import upgrade
from ozmimic.dialogs.engine import marginals_json
from ozmimic.domain import load_domain
from ozmimic.settings import Settings

DIALOGS = int(os.environ.get("BROWSE_DIALOGS", "100000"))
TURNS = 15
TEMPLATES = 40
ROBOTS = [f"robot-{i}" for i in range(10)]
MODES = ["wizard", "dagger", "autonomous"]
USER_TYPES = ["interested", "passive", "chatter"]
TAGS = ["gt:interested", "gt:passive", "gt:chatter", "study-a", "study-b"]
REPEATS = 200
ADMIN_DSN = "host=127.0.0.1 port=5432 user=postgres dbname=postgres"
START = datetime(2026, 1, 1, tzinfo=UTC)


def copy_text(value: Any) -> str:
    """One field in COPY text format."""
    if value is None:
        return "\\N"
    if isinstance(value, bool):
        return "t" if value else "f"
    if isinstance(value, dict | list):
        value = json.dumps(value)
    return str(value).replace("\\", "\\\\").replace("\t", "\\t").replace("\n", "\\n")


def template_dialogs(seed: int) -> list[list[dict[str, Any]]]:
    """Real filter output for random 15-turn dialogs: the turn rows minus their dialog id."""
    domain = load_domain("museum")
    tracker = BeliefTracker(DialogModel.from_domain(domain))
    rng = random.Random(seed)
    acts = [a for a in domain.system_act_names if a != domain.end_act]
    templates = []
    for _ in range(TEMPLATES):
        state = tracker.initial_state()
        posterior = tracker.posterior(state)
        rows = []
        for number in range(1, TURNS + 1):
            act = domain.end_act if number == TURNS else rng.choice(acts)
            user = rng.choice(domain.user_act_names)
            observation = {"user_act": user, "attention": rng.random() < 0.7}
            ranking = [{"action": rng.choice(acts), "p": 0.6}, {"action": act, "p": 0.3}]
            suggestion = {"action": ranking[0]["action"], "confidence": 0.6, "ranking": ranking}
            features = [float(x) for x in posterior.features]
            state, posterior = tracker.update(
                state, act, Evidence(user_act=user, attention=observation["attention"])
            )
            rows.append(
                {
                    "turn": number,
                    "features": features,
                    "suggestion": suggestion,
                    "act": act,
                    "summary_act": domain.summary_of(act),
                    "observation": observation,
                    "belief_state": state.to_dict(),
                    "marginals": marginals_json(posterior.marginals),
                }
            )
        templates.append(rows)
    return templates


TURN_COLUMNS = [
    "dialog_id",
    "turn",
    "opened_at",
    "model_version_id",
    "features",
    "suggestion",
    "teacher_turn",
    "act",
    "summary_act",
    "source",
    "confidence",
    "decided_by",
    "decided_at",
    "decision_latency_ms",
    "label",
    "label_by",
    "label_at",
    "excluded",
    "observation",
    "observed_at",
    "belief_state",
    "marginals",
]
DIALOG_COLUMNS = [
    "id",
    "robot",
    "mode",
    "beta",
    "metadata",
    "status",
    "current_turn",
    "belief",
    "marginals",
    "seed",
    "model_version_id",
    "created_by",
    "created_at",
    "ended_at",
    "end_reason",
    "excluded",
]


def load(url_dsn: str, seed: int) -> dict[str, int]:
    """COPY the dialogs, turns and tags; returns row counts."""
    rng = random.Random(seed)
    templates = template_dialogs(seed)
    # Template text per turn, minus the per-dialog fields (id, times, label).
    fixed = [
        [
            {
                "features": copy_text(t["features"]),
                "suggestion": copy_text(t["suggestion"]),
                "observation": copy_text(t["observation"]),
                "belief_state": copy_text(t["belief_state"]),
                "marginals": copy_text(t["marginals"]),
                "act": t["act"],
                "summary_act": str(t["summary_act"]),
            }
            for t in rows
        ]
        for rows in templates
    ]
    unlabeled_dialogs = 0
    tags = 0
    with psycopg.connect(url_dsn) as connection, connection.cursor() as cursor:
        cursor.execute("SET default_toast_compression = 'lz4'")
        with cursor.copy(f"COPY dialogs ({', '.join(DIALOG_COLUMNS)}) FROM STDIN") as copy:
            for dialog_id in range(1, DIALOGS + 1):
                template = templates[dialog_id % TEMPLATES]
                created = START + timedelta(minutes=5 * dialog_id)
                fields = [
                    dialog_id,
                    ROBOTS[rng.randrange(len(ROBOTS))],
                    MODES[rng.randrange(len(MODES))],
                    0.5,
                    {"user_type": USER_TYPES[rng.randrange(3)]},
                    "ended",
                    TURNS,
                    template[-1]["belief_state"],
                    template[-1]["marginals"],
                    rng.randrange(2**31),
                    1 + dialog_id * 5 // (DIALOGS + 1),
                    "robot:bench",
                    created.isoformat(),
                    (created + timedelta(minutes=3)).isoformat(),
                    "end_act",
                    False,
                ]
                copy.write("\t".join(copy_text(f) for f in fields) + "\n")
        connection.commit()
        # One dialog in twenty still has turns waiting for a label.
        unlabeled = {
            dialog_id: set(rng.sample(range(TURNS), 2))
            for dialog_id in range(1, DIALOGS + 1)
            if rng.random() < 0.05
        }
        unlabeled_dialogs = len(unlabeled)
        # Two connections: the server parses and compresses the JSON on both cores.
        halves = [range(1, DIALOGS // 2 + 1), range(DIALOGS // 2 + 1, DIALOGS + 1)]
        with ThreadPoolExecutor(len(halves)) as pool:
            for done in [pool.submit(copy_turns, url_dsn, fixed, h, unlabeled) for h in halves]:
                done.result()
        with cursor.copy(
            "COPY dialog_tags (dialog_id, tag, created_by, created_at) FROM STDIN"
        ) as copy:
            for dialog_id in range(1, DIALOGS + 1):
                if rng.random() < 0.1:
                    tags += 1
                    tag = TAGS[rng.randrange(len(TAGS))]
                    copy.write(f"{dialog_id}\t{tag}\tresearcher:bench\t{START.isoformat()}\n")
        cursor.execute("SELECT setval(pg_get_serial_sequence('dialogs', 'id'), %s)", (DIALOGS,))
        connection.commit()
    with psycopg.connect(url_dsn, autocommit=True) as connection:
        connection.execute("VACUUM ANALYZE")
    return {
        "dialogs": DIALOGS,
        "turns": DIALOGS * TURNS,
        "tags": tags,
        "unlabeled": unlabeled_dialogs,
    }


def copy_turns(
    url_dsn: str,
    fixed: list[list[dict[str, str]]],
    dialog_ids: range,
    unlabeled: dict[int, set[int]],
) -> None:
    """COPY the turns of `dialog_ids` on a connection of its own."""
    with psycopg.connect(url_dsn) as connection, connection.cursor() as cursor:
        # lz4 compresses the large JSON values several times faster than the default pglz.
        cursor.execute("SET default_toast_compression = 'lz4'")
        with cursor.copy(f"COPY turns ({', '.join(TURN_COLUMNS)}) FROM STDIN") as copy:
            chunk: list[str] = []
            for dialog_id in dialog_ids:
                created = START + timedelta(minutes=5 * dialog_id)
                empty = unlabeled.get(dialog_id, set())
                for index, t in enumerate(fixed[dialog_id % TEMPLATES]):
                    at = (created + timedelta(seconds=10 * index)).isoformat()
                    label = "\\N" if index in empty else t["act"]
                    chunk.append(
                        f"{dialog_id}\t{index + 1}\t{at}\t1\t{t['features']}\t{t['suggestion']}\t"
                        f"t\t{t['act']}\t{t['summary_act']}\twizard\t\\N\twizard:bench\t{at}\t"
                        f"850.0\t{label}\twizard:bench\t{at}\tf\t{t['observation']}\t{at}\t"
                        f"{t['belief_state']}\t{t['marginals']}\n"
                    )
                if len(chunk) >= 3000:
                    copy.write("".join(chunk))
                    chunk = []
            copy.write("".join(chunk))
        connection.commit()


def extra_versions(url_dsn: str) -> None:
    """Versions 2–5 (copies of θ) so the model-version filter has something to choose."""
    with psycopg.connect(url_dsn) as connection:
        for _ in range(4):
            connection.execute(
                "INSERT INTO model_versions (domain, source, theta, metrics, n_dialogs, created_by,"
                " created_at) SELECT domain, 'retrain', theta, metrics, 0, 'bench', now()"
                " FROM model_versions WHERE id = 1"
            )


def timed(call: Callable[[], Any], repeats: int) -> list[float]:
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        samples.append((time.perf_counter() - started) * 1000.0)
    return samples


def p95(samples: list[float]) -> float:
    return statistics.quantiles(samples, n=20)[18]


def report(name: str, samples: list[float]) -> None:
    print(f"{name:<44} p50 {statistics.median(samples):7.2f} ms   p95 {p95(samples):7.2f} ms")


def filters(rng: random.Random) -> Iterator[dict[str, Any]]:
    day = timedelta(days=1)
    while True:
        choice = rng.randrange(7)
        if choice == 0:
            yield {"robot": rng.choice(ROBOTS)}
        elif choice == 1:
            yield {"robot": rng.choice(ROBOTS), "mode": rng.choice(MODES)}
        elif choice == 2:
            yield {"tag": rng.choice(TAGS)}
        elif choice == 3:
            yield {"user_type": rng.choice(USER_TYPES), "status": "ended"}
        elif choice == 4:
            yield {"unlabeled": "true"}
        elif choice == 5:
            yield {"model_version": rng.randrange(1, 6), "robot": rng.choice(ROBOTS)}
        else:
            start = START + rng.randrange(0, 300) * day
            yield {"created_from": start.isoformat(), "created_to": (start + 30 * day).isoformat()}


def main() -> None:
    name = f"ozmimic_bench_{secrets.token_hex(4)}"
    with psycopg.connect(ADMIN_DSN, autocommit=True) as connection:
        connection.execute(f'CREATE DATABASE "{name}"')
    url = f"postgresql+psycopg://postgres@127.0.0.1:5432/{name}"
    dsn = f"host=127.0.0.1 port=5432 user=postgres dbname={name}"
    try:
        upgrade(url)
        credentials = seed_accounts(url)
        settings = Settings(
            env="test",
            database_url=url,
            admin_password=None,
            secret_key="bench-secret-0123456789",
            scheduler=False,
        )
        with TestClient(create_app(settings)):
            pass  # the lifespan stores the hand-crafted version 1
        extra_versions(dsn)
        started = time.perf_counter()
        counts = load(dsn, seed=7)
        seconds = time.perf_counter() - started
        print(
            f"loaded {counts['dialogs']:,} dialogs, {counts['turns']:,} turns, {counts['tags']:,} "
            f"tags ({counts['unlabeled']:,} dialogs with unlabeled turns) in {seconds:.1f} s"
        )
        headers = {"Authorization": f"Bearer {credentials.researcher_token}"}
        rng = random.Random(11)
        with TestClient(create_app(settings)) as client, psycopg.connect(dsn) as raw:

            def get(path: str, **params: Any) -> Any:
                response = client.get(path, params=params, headers=headers)
                assert response.status_code == 200, response.text
                return response.json()

            # Warm up caches and the model cache, as a running server would be.
            for _ in range(20):
                get("/api/v1/review/dialogs", robot="robot-1")
                get(f"/api/v1/review/dialogs/{rng.randrange(1, DIALOGS)}")
            select_one = timed(lambda: raw.execute("SELECT 1").fetchone(), REPEATS)
            no_op = timed(lambda: get("/api/v1/auth/me"), REPEATS)
            picks = filters(rng)

            by_filter: dict[str, list[float]] = {}

            def page() -> None:
                params = next(picks)
                kind = "+".join(k for k in sorted(params) if k != "created_to")
                if rng.random() < 0.5:
                    params["cursor"] = rng.randrange(2, DIALOGS)
                started = time.perf_counter()
                body = get("/api/v1/review/dialogs", limit=50, **params)
                by_filter.setdefault(kind, []).append((time.perf_counter() - started) * 1000)
                assert body["items"] or "created_from" in params or "cursor" in params

            pages = timed(page, REPEATS * 2)
            replays = timed(
                lambda: get(f"/api/v1/review/dialogs/{rng.randrange(1, DIALOGS + 1)}"), REPEATS
            )
            depth = DIALOGS // len(ROBOTS)
            offsets = timed(
                lambda: get(
                    "/api/v1/dialogs",
                    robot=rng.choice(ROBOTS),
                    limit=50,
                    offset=rng.randrange(0, depth - 50),
                ),
                REPEATS // 4,
            )
        report("bare SELECT 1 round trip", select_one)
        report("GET /api/v1/auth/me (authenticated no-op)", no_op)
        report("list with OFFSET (plain /dialogs, robot)", offsets)
        for kind, samples in sorted(by_filter.items()):
            report(f"  page filtered by {kind}", samples)
        report("browse page, keyset, mixed filters", pages)
        report("replay of one 15-turn dialog", replays)
        base = p95(no_op)
        print(
            f"p95 filtered page {p95(pages):.1f} ms, p95 replay {p95(replays):.1f} ms "
            f"(goal < 100 ms each) on {DIALOGS:,} dialogs x {TURNS} turns; "
            f"{p95(pages) / base:.1f}x / {p95(replays) / base:.1f}x an authenticated no-op"
        )
    finally:
        with psycopg.connect(ADMIN_DSN, autocommit=True) as connection:
            connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


if __name__ == "__main__":
    main()
