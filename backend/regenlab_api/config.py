"""Service settings, read from the environment (see README: Configuration)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from regenlab_core.logio.limits import (
    DEFAULT_MAX_CHUNK_BYTES,
    DEFAULT_MAX_DECOMPRESSED_BYTES,
    DEFAULT_MAX_SAMPLES,
    ReadLimits,
)
from regenlab_worker.tls import check_tls_files

DEFAULT_MAX_UPLOAD_BYTES = 1 << 30


class Settings(BaseSettings):
    """All configuration of one RegenLab deployment.  Environment names are upper case."""

    model_config = SettingsConfigDict(env_prefix="", extra="ignore", frozen=True)

    regenlab_env: str = Field("development", description="development | production (HSTS, secure cookies)")
    regenlab_data_dir: Path = Field(Path("var"), description="blobs, the default SQLite database, local state")
    database_url: str = Field("", description="SQLAlchemy URL; empty = SQLite in the data directory")
    regenlab_scheduler_address: str = Field("", description="Dask scheduler (tcp://host:port); empty = embedded cluster")
    regenlab_dask_tls_ca_file: str = Field("", description="CA certificate (PEM) of an external Dask cluster's TLS")
    regenlab_dask_tls_cert_file: str = Field("", description="this party's certificate (PEM), signed by that CA")
    regenlab_dask_tls_key_file: str = Field("", description="the private key (PEM) of that certificate")
    regenlab_local_workers: int = Field(1, ge=1, le=64, description="processes of the embedded cluster")
    regenlab_max_upload_bytes: int = Field(DEFAULT_MAX_UPLOAD_BYTES, gt=0, description="upload size limit [bytes]")
    regenlab_max_chunk_bytes: int = Field(
        DEFAULT_MAX_CHUNK_BYTES, gt=0,
        description="uncompressed size one MCAP chunk may declare, and longest record read whole [bytes]; 413 beyond")
    regenlab_max_decompressed_bytes: int = Field(
        DEFAULT_MAX_DECOMPRESSED_BYTES, gt=0,
        description="uncompressed sizes of all chunks of one log, summed [bytes]; 413 beyond")
    regenlab_max_samples: int = Field(DEFAULT_MAX_SAMPLES, gt=0, description="samples of one log; 413 beyond")
    regenlab_token_ttl_s: int = Field(12 * 3600, gt=0, description="lifetime of an access token [s]")
    regenlab_auth_cache_ttl_s: float = Field(
        2.0, ge=0, description="how long one API process believes a token it found valid [s] (see auth_cache); 0 = off")
    regenlab_login_max_failures: int = Field(
        10, ge=1, description="failed logins of one account within the window before it is refused (see login_throttle)")
    regenlab_login_window_s: float = Field(300.0, gt=0, description="the failed-login window [s]")
    regenlab_job_lease_s: float = Field(30.0, gt=0, description="a running job's lease [s]; renewed by heartbeats")
    regenlab_job_max_attempts: int = Field(3, ge=1, description="attempts before a job is failed")
    regenlab_dispatch_interval_s: float = Field(1.0, gt=0, description="how often the dispatcher looks for work [s]")

    @field_validator("regenlab_env")
    @classmethod
    def _known_env(cls, value: str) -> str:
        if value not in ("development", "production"):
            raise ValueError("REGENLAB_ENV must be development or production")
        return value

    @model_validator(mode="after")
    def _dask_tls_files_all_or_none(self) -> "Settings":
        files = (self.regenlab_dask_tls_ca_file, self.regenlab_dask_tls_cert_file, self.regenlab_dask_tls_key_file)
        if any(files):
            check_tls_files(*files)
        return self

    @property
    def sqlalchemy_url(self) -> str:
        """The database URL, with SQLite in the data directory by default and psycopg 3 for PostgreSQL."""
        url = self.database_url or f"sqlite:///{(self.regenlab_data_dir / 'regenlab.db').resolve()}"
        if url.startswith("postgresql://") or url.startswith("postgres://"):
            url = "postgresql+psycopg://" + url.split("://", 1)[1]
        return url

    @property
    def read_limits(self) -> ReadLimits:
        """What reading one log may take, for every `read_trial` of the service."""
        return ReadLimits(max_chunk_bytes=self.regenlab_max_chunk_bytes,
                          max_decompressed_bytes=self.regenlab_max_decompressed_bytes,
                          max_samples=self.regenlab_max_samples)

    @property
    def blob_dir(self) -> Path:
        return self.regenlab_data_dir / "blobs"
