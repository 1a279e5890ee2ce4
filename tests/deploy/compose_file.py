"""Reading docker-compose.yml, the Dockerfiles and deploy/.env.example for the deploy tests."""

from __future__ import annotations

import re
import shlex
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


#: Services that run Python (ours and Flower): each runs as a fixed non-root uid:gid, with a
#: read-only root file system and a /tmp tmpfs, no capabilities and no-new-privileges.
PYTHON_SERVICES = (*BUILT, "flower")
#: Services that start sandbox children running LLM-written code (training, test drives,
#: rollouts, evaluation): these above all must keep a read-only root.
SANDBOX_HOSTS = ("restructurer", "trainer", "evaluator", "simulator")
#: Third-party services that run as their images' own non-root users.
IMAGE_USERS = {"redis": "redis", "postgres": "postgres"}
#: Settings that name a place a service writes: each must lie on a tmpfs or a volume.
WRITTEN_PATHS = ("HOME", "TMPDIR", "XDG_CACHE_HOME", "MPLCONFIGDIR", "INTERPRET_LLM_CACHE_DIR",
                 "INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR", "INTERPRET_JOBS_HEARTBEAT_FILE")


def environment(service: dict[str, Any]) -> dict[str, str]:
    """A service's environment as a mapping (the list form `NAME=value` too)."""
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.partition("=")[::2] for item in env)
    return {name: "" if value is None else str(value) for name, value in env.items()}


def tmpfs_targets(service: dict[str, Any]) -> list[str]:
    """Where a service mounts a tmpfs (`/tmp:size=64m` -> `/tmp`)."""
    tmpfs = service.get("tmpfs") or []
    return [entry.split(":", 1)[0] for entry in ([tmpfs] if isinstance(tmpfs, str) else tmpfs)]


def writable_volume_targets(service: dict[str, Any]) -> list[str]:
    """Where a service mounts a volume or bind mount it may write (not `:ro`)."""
    targets = []
    for volume in service.get("volumes") or []:
        if isinstance(volume, dict):
            if not volume.get("read_only"):
                targets.append(volume["target"])
            continue
        parts = volume.split(":")
        if len(parts) == 1:
            targets.append(parts[0])
        elif not (len(parts) > 2 and "ro" in parts[2].split(",")):
            targets.append(parts[1])
    return targets


def is_under(path: str, directory: str) -> bool:
    return path == directory or path.startswith(directory.rstrip("/") + "/")


def numeric_user(spec: str) -> tuple[int, int] | None:
    """`uid:gid` as two integers; None for a name or a uid without a gid."""
    match = re.fullmatch(r"(\d+):(\d+)", str(spec))
    return (int(match[1]), int(match[2])) if match else None


def dockerfile_instructions(dockerfile: str) -> list[tuple[str, str]]:
    """A Dockerfile's instructions as (KEYWORD, arguments), continuations joined, comments out."""
    instructions: list[tuple[str, str]] = []
    pending = ""
    for line in (ROOT / dockerfile).read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("#") or (not stripped and not pending):
            continue
        if stripped.endswith("\\"):
            pending += stripped[:-1] + " "
            continue
        keyword, _, arguments = (pending + stripped).partition(" ")
        instructions.append((keyword.upper(), " ".join(arguments.split())))
        pending = ""
    if pending:
        keyword, _, arguments = pending.partition(" ")
        instructions.append((keyword.upper(), " ".join(arguments.split())))
    return instructions


def dockerfile_env(dockerfile: str) -> dict[str, str]:
    """The `ENV name=value ...` settings of a Dockerfile (the last one wins)."""
    env: dict[str, str] = {}
    for keyword, arguments in dockerfile_instructions(dockerfile):
        if keyword == "ENV":
            for pair in shlex.split(arguments):
                name, _, value = pair.partition("=")
                env[name] = value
    return env


def dockerfile_user(dockerfile: str) -> str | None:
    """The user the image's processes run as: its last `USER` (None without one)."""
    users = [arguments for keyword, arguments in dockerfile_instructions(dockerfile)
             if keyword == "USER"]
    return users[-1] if users else None
