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
TEST_OVERRIDE = ROOT / "deploy" / "compose.test.yml"
#: The one Dockerfile of the Python services, one target (stage) per image.
DOCKERFILE = "deploy/Dockerfile"
INSTALL_SCRIPT = ROOT / "deploy" / "install-python.sh"
#: Services built from this repository and the Dockerfile target each uses.
BUILT = {"store": "store", "simulator": "simulator", "gateway": "gateway",
         "restructurer": "restructurer", "trainer": "trainer", "evaluator": "trainer",
         "reconciler": "trainer", "flower": "flower"}
#: Images that must not carry torch (their services never import it).
WITHOUT_TORCH = ("store", "gateway", "flower")
WORKERS = {"restructurer": "restructure", "trainer": "train", "evaluator": "evaluate"}


def compose() -> dict[str, Any]:
    return yaml.safe_load(COMPOSE.read_text())


def compose_test_override() -> dict[str, Any]:
    return yaml.safe_load(TEST_OVERRIDE.read_text())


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


#: Services that run Python (all of them ours): each runs as a fixed non-root uid:gid, with a
#: read-only root file system and a /tmp tmpfs, no capabilities and no-new-privileges.
PYTHON_SERVICES = tuple(BUILT)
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


def parse_instructions(text: str) -> list[tuple[str, str]]:
    """Instructions as (KEYWORD, arguments), continuations joined, comments out."""
    instructions: list[tuple[str, str]] = []
    pending = ""
    for line in text.splitlines():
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


def dockerfile_stages() -> dict[str, tuple[str, list[tuple[str, str]]]]:
    """deploy/Dockerfile's stages: name -> (what it starts FROM, its own instructions)."""
    stages: dict[str, tuple[str, list[tuple[str, str]]]] = {}
    current: list[tuple[str, str]] | None = None
    for keyword, arguments in parse_instructions((ROOT / DOCKERFILE).read_text()):
        if keyword == "FROM":
            words = arguments.split()
            assert len(words) == 3 and words[1].upper() == "AS", f"unnamed stage: FROM {arguments}"
            current = []
            stages[words[2]] = (words[0], current)
        elif current is not None:
            current.append((keyword, arguments))
    return stages


def stage_chain(target: str) -> list[str]:
    """The stages a target is built on, the first one (FROM an image) first."""
    stages, chain = dockerfile_stages(), [target]
    while stages[chain[0]][0] in stages:
        chain.insert(0, stages[chain[0]][0])
    return chain


def dockerfile_instructions(target: str) -> list[tuple[str, str]]:
    """Everything the image of a target is made of: its stage and those it is built on."""
    stages = dockerfile_stages()
    return [instruction for name in stage_chain(target) for instruction in stages[name][1]]


def dockerfile_env(target: str) -> dict[str, str]:
    """The `ENV name=value ...` settings of a target's image (the last one wins)."""
    env: dict[str, str] = {}
    for keyword, arguments in dockerfile_instructions(target):
        if keyword == "ENV":
            for pair in shlex.split(arguments):
                name, _, value = pair.partition("=")
                env[name] = value
    return env


def dockerfile_user(target: str) -> str | None:
    """The user a target's processes run as: its last `USER` (None without one)."""
    users = [arguments for keyword, arguments in dockerfile_instructions(target)
             if keyword == "USER"]
    return users[-1] if users else None
