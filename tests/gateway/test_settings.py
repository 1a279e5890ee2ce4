"""The gateway's configuration: the development key is refused outside development."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from pydantic import ValidationError

from interpretrt.gateway.settings import DEFAULT_EXPERIMENTER_KEY, GatewaySettings


def test_default_key_is_refused_in_production() -> None:
    with pytest.raises(ValidationError, match="INTERPRET_GATEWAY_EXPERIMENTER_KEY"):
        GatewaySettings(environment="production", experimenter_key=DEFAULT_EXPERIMENTER_KEY)


def test_a_real_key_is_accepted_in_production() -> None:
    settings = GatewaySettings(environment="production", experimenter_key="s3cret-" * 4)
    assert settings.environment == "production"


def test_the_process_refuses_to_start_with_the_default_key() -> None:
    env = {**os.environ, "INTERPRET_GATEWAY_ENVIRONMENT": "production"}
    env.pop("INTERPRET_GATEWAY_EXPERIMENTER_KEY", None)
    result = subprocess.run([sys.executable, "-m", "interpretrt.gateway"], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "INTERPRET_GATEWAY_EXPERIMENTER_KEY" in result.stderr
