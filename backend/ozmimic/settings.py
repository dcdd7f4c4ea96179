"""Service configuration: one pydantic-settings class, environment prefix ``OZMIMIC_``."""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

from pydantic import AliasChoices, Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# Values that mean "nobody chose a secret"; refused outside development.
PLACEHOLDER_SECRETS = frozenset(
    {
        "",
        "changeme",
        "change-me",
        "changethis",
        "secret",
        "password",
        "admin",
        "dev-insecure-secret",
    }
)
DEV_SECRET_KEY = "dev-insecure-secret"


class Settings(BaseSettings):
    """Everything the service reads from the environment (``OZMIMIC_*``) or a ``.env`` file."""

    model_config = SettingsConfigDict(env_prefix="OZMIMIC_", env_file=".env", extra="ignore")

    env: Literal["development", "production", "test"] = "development"
    database_url: str = "sqlite:///var/ozmimic.db"
    domain: str = "museum"
    admin_password: str | None = None
    secret_key: str = DEV_SECRET_KEY
    # Cookies over plain http on loopback need secure=False; production behind TLS sets True.
    cookie_secure: bool = False
    session_hours: float = 12.0
    max_body_bytes: int = Field(default=64 * 1024, ge=1024)
    # The workbench's JSONL/CSV imports (/api/v1/review/import/...) may be this large.
    import_max_bytes: int = Field(default=256 * 1024 * 1024, ge=1024)
    max_wait_seconds: float = Field(default=30.0, gt=0)
    # Bearer tokens seen in the last this-many seconds skip the lookup (0: look up always).
    auth_cache_seconds: float = Field(default=5.0, ge=0, le=300)
    # Admission control (ops.admission): API requests in progress per process, long-polls and
    # the event stream not counted; one more waits up to this long for a place, then gets
    # 503 with Retry-After, well before a client's timeout (RobotClient: 30 s).
    max_in_flight: int = Field(default=128, ge=1, le=100_000)
    admission_wait_seconds: float = Field(default=2.0, ge=0, le=60)
    overload_retry_after_seconds: int = Field(default=1, ge=1, le=300)
    login_max_failures: int = Field(default=5, ge=1)
    login_window_seconds: float = Field(default=60.0, gt=0)
    # Lifelong learning (Algorithm 1): H, E, the time trigger, the gate, β_i.
    # OZMIMIC_HORIZON_DIALOGS (H) is the documented name; OZMIMIC_RETRAIN_HORIZON still works.
    retrain_horizon: int = Field(
        default=80,
        ge=1,
        validation_alias=AliasChoices(
            "OZMIMIC_HORIZON_DIALOGS", "OZMIMIC_RETRAIN_HORIZON", "retrain_horizon"
        ),
    )
    retrain_every_dialogs: int = Field(default=20, ge=0)  # E; 0: no dialog trigger
    # supervised mode: a proposal's countdown unless the domain gives the act its own.
    supervised_countdown_seconds: float = Field(default=3.0, gt=0, le=600)
    # A dialog whose robot has been silent this long is marked stale (0: never).
    stale_after_seconds: float = Field(default=600.0, ge=0)
    retrain_interval_minutes: float = Field(default=0.0, ge=0)  # 0: no time trigger
    retrain_check_seconds: float = Field(default=2.0, gt=0)  # how often E is checked
    # How long a thread may hold the GIL while others wait (Python's default: 5 ms). Every
    # SQLite call gives up the GIL; at 5 ms, getting it back costs a turn more than its work.
    gil_switch_interval_ms: float = Field(default=0.5, gt=0, le=100)
    # Threads for sync endpoints (anyio's default is 40); SQLite writers wait in them.
    worker_threads: int = Field(default=128, ge=8, le=1024)
    retrain_executor: Literal["process", "thread"] = "process"
    # Held-out teacher data: dialogs whose id is a multiple of this (1: none held out).
    retrain_holdout_every: int = Field(default=5, ge=1)
    regression_tolerance: float = Field(default=0.02, ge=0, le=1)
    beta_schedule: Literal["until_full", "exponential", "constant"] = "until_full"
    beta_initial: float = Field(default=1.0, ge=0, le=1)
    beta_decay: float = Field(default=0.5, ge=0, le=1)
    # False: this process serves HTTP only (`serve --no-scheduler`; a worker retrains).
    scheduler: bool = True
    active_model_poll_seconds: float = Field(default=0.5, gt=0)
    static_dir: str | None = None
    event_buffer: int = Field(default=2000, ge=10)
    # Logs of `ozmimic serve`: one JSON object per line (with the request id) or plain text.
    log_format: Literal["json", "text"] = "json"
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"

    @model_validator(mode="after")
    def _refuse_placeholders_outside_development(self) -> Settings:
        if self.env == "production":
            if self.secret_key.strip().lower() in PLACEHOLDER_SECRETS or len(self.secret_key) < 16:
                raise ValueError(
                    "OZMIMIC_SECRET_KEY must be set to a random value of at least 16 characters "
                    "in production"
                )
            if (
                self.admin_password is not None
                and self.admin_password.strip().lower() in PLACEHOLDER_SECRETS
            ):
                raise ValueError("OZMIMIC_ADMIN_PASSWORD is a placeholder; choose a real password")
        if self.admin_password is not None and len(self.admin_password) < 8:
            raise ValueError("OZMIMIC_ADMIN_PASSWORD must have at least 8 characters")
        return self

    @property
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")


@lru_cache
def get_settings() -> Settings:
    return Settings()
