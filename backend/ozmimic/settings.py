"""Service configuration: one pydantic-settings class, environment prefix ``OZMIMIC_``."""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

from pydantic import Field, model_validator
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
    max_wait_seconds: float = Field(default=30.0, gt=0)
    login_max_failures: int = Field(default=5, ge=1)
    login_window_seconds: float = Field(default=60.0, gt=0)
    retrain_horizon: int = Field(default=80, ge=1)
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
