"""Reading docker-compose.yml, the Dockerfiles and deploy/.env.example for the deploy tests."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker-compose.yml"
ENV_EXAMPLE = ROOT / "deploy" / ".env.example"
CONFIGURATION_DOC = ROOT / "docs" / "configuration.md"
#: Services built from this repository and the Dockerfile each uses.
BUILT = {"store": "services/store/Dockerfile", "simulator": "services/simulator/Dockerfile",
         "gateway": "services/gateway/Dockerfile",
         "restructurer": "services/restructurer/Dockerfile",
         "trainer": "services/trainer/Dockerfile", "evaluator": "services/trainer/Dockerfile",
         "reconciler": "services/trainer/Dockerfile"}
WORKERS = {"restructurer": "restructure", "trainer": "train", "evaluator": "evaluate"}


def compose() -> dict[str, Any]:
    return yaml.safe_load(COMPOSE.read_text())


def interpolated_variables(text: str) -> set[str]:
    """Variables the compose file reads from the environment (`${NAME...}`, not `$${...}`)."""
    return set(re.findall(r"(?<!\$)\$\{([A-Z_][A-Z0-9_]*)", text))


def env_example() -> dict[str, str]:
    pairs = {}
    for line in ENV_EXAMPLE.read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            name, _, value = line.partition("=")
            pairs[name.strip()] = value.strip()
    return pairs
