"""Prometheus metrics of the process (default registry, so one set however many apps exist)."""

from __future__ import annotations

from prometheus_client import Counter, Gauge, Histogram, disable_created_metrics

# The `_created` series double every metric and no dashboard of ours reads them.
disable_created_metrics()

# Seconds; a turn is usually a few ms, a retrain seconds to minutes.
TURN_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)
RETRAIN_BUCKETS = (0.1, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0)

# Operations that make up the turn loop, by their OpenAPI operation id.
TURN_OPERATIONS = {
    "postObservation": "observation",
    "postDecision": "decision",
    "createDialog": "open",
}

HTTP_REQUESTS = Counter(
    "ozmimic_http_requests_total",
    "HTTP requests served, by route template, method and status code.",
    ["method", "route", "status"],
)
HTTP_DURATION = Histogram(
    "ozmimic_http_request_duration_seconds",
    "Time to serve an HTTP request, by route template and method.",
    ["method", "route"],
    buckets=TURN_BUCKETS,
)
TURN_LATENCY = Histogram(
    "ozmimic_turn_latency_seconds",
    "Server time of one turn-loop step (observation: belief update + next turn opened).",
    ["step"],
    buckets=TURN_BUCKETS,
)
RETRAIN_DURATION = Histogram(
    "ozmimic_retrain_duration_seconds",
    "Wall time of a retrain (EM + policy), by outcome.",
    ["outcome"],
    buckets=RETRAIN_BUCKETS,
)
ACTIVE_MODEL_VERSION = Gauge(
    "ozmimic_active_model_version",
    "Id of the model version the database names active (read at scrape time).",
)
LOADED_MODEL_VERSION = Gauge(
    "ozmimic_loaded_model_version",
    "Id of the model version this process has loaded (0 before the first turn).",
)
DATABASE_UP = Gauge("ozmimic_database_up", "1 if the last readiness check reached the database.")
OVERLOAD_REJECTIONS = Counter(
    "ozmimic_overload_rejections_total",
    "API requests answered 503 overloaded (OZMIMIC_MAX_IN_FLIGHT in progress, no place freed "
    "within OZMIMIC_ADMISSION_WAIT_SECONDS).",
)


def observe_request(method: str, route: str, status: int, seconds: float, operation: str) -> None:
    HTTP_REQUESTS.labels(method, route, str(status)).inc()
    HTTP_DURATION.labels(method, route).observe(seconds)
    step = TURN_OPERATIONS.get(operation)
    if step is not None and status < 400:
        TURN_LATENCY.labels(step).observe(seconds)


def observe_retrain(seconds: float, outcome: str) -> None:
    """Called by the retrain code path (HTTP, CLI, scheduler) once a retrain ends."""
    RETRAIN_DURATION.labels(outcome).observe(seconds)
