"""Request bodies of the simulator's REST API (pydantic models; a bad field is a 422 naming it)."""

from __future__ import annotations

import base64
import binascii
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.suite_conditions import MAX_STEPS, PROFILES, TRACK_SEED_LIMIT


class PolicySpec(BaseModel):
    """Which policy drives: a scripted teacher by name, or a trained policy artefact."""

    model_config = ConfigDict(extra="forbid")

    teacher: str | None = Field(None, description="A teacher's name, e.g. 'expert'.")
    artifact: str | None = Field(
        None, description="A policy artefact (.safetensors bytes), base64-encoded."
    )

    @model_validator(mode="after")
    def _exactly_one(self) -> PolicySpec:
        if (self.teacher is None) == (self.artifact is None):
            raise ValueError("give exactly one of 'teacher' (e.g. \"expert\") and 'artifact' "
                             "(base64 of a .safetensors policy artefact)")
        return self

    @field_validator("artifact")
    @classmethod
    def _base64(cls, value: str | None) -> str | None:
        if value is not None:
            try:
                base64.b64decode(value, validate=True)
            except (binascii.Error, ValueError) as error:
                raise ValueError(f"'artifact' is not valid base64 ({error})") from error
        return value

    def artifact_bytes(self) -> bytes:
        assert self.artifact is not None
        return base64.b64decode(self.artifact)


def _start(value: Any) -> StartConfig:
    if isinstance(value, StartConfig):
        return value
    return StartConfig.from_dict(value)  # ValueError names the field inside start


class RolloutRequest(BaseModel):
    """`POST /v1/rollouts`."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)

    policy: PolicySpec
    track_seed: int = Field(..., ge=0, le=TRACK_SEED_LIMIT)
    start: dict[str, Any] | None = Field(
        None, description="A start configuration (StartConfig fields); default: nominal."
    )
    noise: Literal["low", "high"] | None = None
    noise_seed: int = Field(0, ge=0, le=TRACK_SEED_LIMIT)
    max_steps: int = Field(MAX_STEPS, ge=1, le=MAX_STEPS)

    @field_validator("start")
    @classmethod
    def _check_start(cls, value: dict[str, Any] | None) -> dict[str, Any] | None:
        if value is not None:
            _start(value)
        return value

    def start_config(self) -> StartConfig:
        return StartConfig.from_dict(self.start)


class EvaluationRequest(BaseModel):
    """`POST /v1/evaluations`."""

    model_config = ConfigDict(extra="forbid")

    policy: PolicySpec
    train_seed: int = Field(..., ge=0, le=TRACK_SEED_LIMIT)
    profile: Literal[tuple(PROFILES)] = "paper"  # type: ignore[valid-type]  # built from PROFILES
