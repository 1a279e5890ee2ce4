"""docker-compose.yml against the Compose specification and against what the system needs."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.deploy.compose_file import (
    BUILT,
    COMPOSE,
    DOCKERFILE,
    IMAGE_USERS,
    INSTALL_SCRIPT,
    PYTHON_SERVICES,
    ROOT,
    SANDBOX_HOSTS,
    WITHOUT_TORCH,
    WORKERS,
    WRITTEN_PATHS,
    compose,
    compose_test_override,
    dockerfile_env,
    dockerfile_instructions,
    dockerfile_stages,
    dockerfile_user,
    env_example,
    environment,
    interpolated_variables,
    is_under,
    numeric_user,
    parse_instructions,
    stage_chain,
    tmpfs_targets,
    writable_volume_targets,
)


def test_the_compose_file_validates_against_the_compose_specification() -> None:
    # The venv's bin/ is not on PATH when pytest runs as .venv/bin/pytest (make test).
    beside_python = Path(sys.executable).with_name("check-jsonschema")
    binary = str(beside_python) if beside_python.exists() else shutil.which("check-jsonschema")
    assert binary, "check-jsonschema is a dev dependency: pip install -e '.[dev]'"
    result = subprocess.run([binary, "--builtin-schema", "vendor.compose-spec", str(COMPOSE)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_part_of_the_system_is_a_service() -> None:
    services = compose()["services"]
    assert set(services) >= {"redis", "postgres", "store", "gateway", "simulator",
                             "restructurer", "trainer", "evaluator", "reconciler", "flower"}
    for name, service in services.items():
        assert "image" in service or "build" in service, f"{name} has neither image nor build"


def test_built_services_use_their_targets_of_the_one_dockerfile() -> None:
    services = compose()["services"]
    stages = dockerfile_stages()
    for name, target in BUILT.items():
        build = services[name]["build"]
        assert build["context"] == "." and build["dockerfile"] == DOCKERFILE, name
        assert build["target"] == target and target in stages, f"{name}: no stage {target}"


def test_every_service_has_a_healthcheck_and_waits_for_healthy_dependencies() -> None:
    services = compose()["services"]
    for name, service in services.items():
        assert service.get("healthcheck", {}).get("test"), f"{name} has no healthcheck"
        for dependency, rule in (service.get("depends_on") or {}).items():
            assert dependency in services, f"{name} depends on unknown {dependency}"
            assert rule == {"condition": "service_healthy"}, f"{name} -> {dependency}: {rule}"
    expect = {"store": {"postgres"}, "gateway": {"redis", "store", "simulator"},
              **{worker: {"redis", "store"} for worker in (*WORKERS, "reconciler")}}
    for name, needed in expect.items():
        assert set(services[name]["depends_on"]) >= needed, name


def test_workers_listen_on_their_queue_and_reach_redis_and_the_store() -> None:
    services = compose()["services"]
    for name, queue in WORKERS.items():
        env = services[name]["environment"]
        assert env["INTERPRET_WORKER_QUEUE"] == queue
        assert env["INTERPRET_JOBS_REDIS_URL"].startswith("redis://redis:6379")
        assert env["INTERPRET_STORE_URL"] == "http://store:8001"
        assert "INTERPRET_STORE_TOKEN" in env["INTERPRET_STORE_TOKEN"]
    gateway = services["gateway"]["environment"]
    assert gateway["INTERPRET_STORE_URL"] == "http://store:8001"
    assert gateway["INTERPRET_JOBS_REDIS_URL"] == gateway["INTERPRET_GATEWAY_REDIS_URL"]
    assert services["store"]["environment"]["INTERPRET_DATABASE_URL"].startswith(
        "postgresql+psycopg://")


def test_production_services_refuse_development_secrets() -> None:
    services = compose()["services"]
    for name, setting in (("store", "INTERPRET_STORE_ENVIRONMENT"),
                          ("gateway", "INTERPRET_GATEWAY_ENVIRONMENT")):
        assert services[name]["environment"][setting] == "production"
    text = COMPOSE.read_text()
    for secret in ("INTERPRET_STORE_TOKEN", "INTERPRET_GATEWAY_EXPERIMENTER_KEY",
                   "POSTGRES_PASSWORD"):
        assert f"${{{secret}:?" in text, f"{secret} must be required, not defaulted"
    assert "dev-store-token" not in text and "dev-experimenter-key" not in text


def test_flower_is_published_on_the_loopback_only_and_always_behind_credentials() -> None:
    flower = compose()["services"]["flower"]
    for mapping in flower.get("ports", []):
        text = mapping if isinstance(mapping, str) else (
            f"{mapping.get('host_ip', '')}:{mapping.get('published', '')}:{mapping['target']}")
        assert text.startswith("127.0.0.1:"), f"Flower is published beyond loopback: {text}"
    assert flower.get("ports"), "Flower publishes no port to the host"
    env = environment(flower)
    assert env["INTERPRET_FLOWER_BASIC_AUTH"].startswith("${INTERPRET_FLOWER_BASIC_AUTH:?"), (
        "Flower's credentials must be required, not defaulted")
    # Started through our entry point (which refuses without credentials), not Flower directly.
    assert "command" not in flower and "entrypoint" not in flower
    cmd = next(arguments for keyword, arguments in dockerfile_instructions(BUILT["flower"])
               if keyword == "CMD")
    assert json.loads(cmd) == ["python", "-m", "interpretrt.jobs.flower"]
    assert flower["build"]["target"] == "flower" and "image" in flower
    assert not str(flower["image"]).startswith("mher/"), "Flower comes from our own image"


def test_the_flower_entry_point_and_the_package_come_from_the_one_install_script() -> None:
    script = INSTALL_SCRIPT.read_text()
    light = script[script.index('"deps light")'):script.index('"project ")')]
    assert "extra flower" in light, "the light environment installs the flower extra"
    pins = (ROOT / "constraints.txt").read_text().splitlines()
    assert any(line.startswith("flower==") for line in pins), "pin flower in constraints.txt"


def test_the_test_override_starts_flower_behind_the_runs_own_credentials() -> None:
    override = compose_test_override()["services"]["flower"]
    assert "profiles" not in override and override["build"]["target"] == "flower"
    script = (ROOT / "deploy" / "compose-test.sh").read_text()
    assert "INTERPRET_FLOWER_BASIC_AUTH=watcher:$(python3 -c 'import secrets;" in script
    assert "for target in store gateway flower " in script, "compose-test.sh builds Flower"


def test_every_variable_the_compose_file_reads_is_in_the_env_example() -> None:
    documented = env_example()
    missing = interpolated_variables(COMPOSE.read_text()) - set(documented)
    assert not missing, f"add {sorted(missing)} to deploy/.env.example"
    for secret in ("INTERPRET_STORE_TOKEN", "INTERPRET_GATEWAY_EXPERIMENTER_KEY",
                   "POSTGRES_PASSWORD"):
        assert documented[secret] == "", f"{secret} must be left for the lab to set"


def test_the_base_image_is_a_build_argument_defaulting_to_the_official_slim_python() -> None:
    instructions = _instructions_of_the_dockerfile()
    assert ("ARG", "BASE_IMAGE=python:3.11-slim") in instructions
    images = {start for start, _ in dockerfile_stages().values()} - set(dockerfile_stages())
    assert images == {"${BASE_IMAGE}"}, f"every stage starts from BASE_IMAGE, not {images}"


@pytest.mark.parametrize("target", sorted(set(BUILT.values())))
def test_final_images_hold_no_build_stage(target: str) -> None:
    # Compilers (BUILD_PACKAGES) and the wheels live in the build stages; an image copies only
    # the virtual environment out of them, and the sources from the context.
    chain = stage_chain(target)
    assert not {"build", "build-light", "build-full"} & set(chain), f"{target} is built on {chain}"
    for keyword, arguments in dockerfile_instructions(target):
        if keyword == "COPY" and arguments.startswith("--from="):
            assert arguments.split()[1:] == ["/opt/venv", "/opt/venv"], arguments
        elif keyword == "COPY":
            assert "WHEELS" not in arguments and "/wheels" not in arguments, arguments


@pytest.mark.parametrize("service", sorted(BUILT))
def test_only_the_store_and_the_gateway_go_without_torch(service: str) -> None:
    copied = " ".join(arguments for keyword, arguments in dockerfile_instructions(BUILT[service])
                      if keyword == "COPY")
    expected = "--from=build-light" if service in WITHOUT_TORCH else "--from=build-full"
    assert expected in copied and copied.count("--from=") == copied.count(expected), copied
    runs = {name: " ".join(arguments for keyword, arguments in body if keyword == "RUN")
            for name, (_, body) in dockerfile_stages().items()}
    assert "install-python.sh deps light" in runs["build-light"]
    assert "install-python.sh deps full" in runs["build-full"]
    for stage in ("light", "full"):
        # The sources and the project after the dependencies: edits to the code leave the
        # environment's layers alone.
        assert "install-python.sh project" in runs[stage], stage
        assert "install-python.sh deps" not in runs[stage], stage


def test_torch_is_installed_in_one_place_pinned_and_from_the_cpu_build() -> None:
    script = INSTALL_SCRIPT.read_text()
    pin = next(line for line in (ROOT / "constraints.txt").read_text().splitlines()
               if line.startswith("torch=="))
    assert f"TORCH={pin}\n" in script, "the install script's pin differs from constraints.txt"
    assert 'PIP="/opt/venv/bin/pip install -c constraints.txt' in script
    installs = [line for line in script.splitlines() if "pip install" in line or "$PIP" in line]
    assert all("/opt/venv/bin/pip install -c constraints.txt" in line or "$PIP" in line
               for line in installs), installs
    for line in installs:
        if "torch" in line.lower():
            assert '"$TORCH"' in line, f"an unpinned torch: {line.strip()}"
    assert 'torch-2.13.0+cpu-' in script, "a local wheel is used only when it is the CPU build"
    assert '"$TORCH" --index-url https://download.pytorch.org/whl/cpu' in script
    assert script.index('"$TORCH"') < script.index("$PIP -r requirements.txt"), (
        "torch goes in before anything that could ask for another build of it")
    # The project's own pin is what the script installs.
    assert f'"{pin}",' in (ROOT / "pyproject.toml").read_text()
    for keyword, arguments in _instructions_of_the_dockerfile():
        assert not (keyword == "RUN" and "pip" in arguments), f"install in the script: {arguments}"


def _instructions_of_the_dockerfile() -> list[tuple[str, str]]:
    return [instruction for _, body in dockerfile_stages().values() for instruction in body] + [
        ("ARG", arguments) for keyword, arguments in _top_level() if keyword == "ARG"]


def _top_level() -> list[tuple[str, str]]:
    text = (ROOT / DOCKERFILE).read_text()
    return parse_instructions(text[:text.index("\nFROM ")])


# --- what the containers may do (docs/deployment.md, "What the containers may do") -----------


def test_every_container_runs_as_a_non_root_user() -> None:
    services = compose()["services"]
    assert set(PYTHON_SERVICES) | set(IMAGE_USERS) == set(services), (
        "a new service: add it to PYTHON_SERVICES or IMAGE_USERS in tests/deploy/compose_file.py")
    for name in PYTHON_SERVICES:
        ids = numeric_user(services[name].get("user", ""))
        assert ids, f"{name}: set `user:` to a numeric uid:gid"
        assert 0 not in ids, f"{name} runs as root ({services[name]['user']})"
    for name, user in IMAGE_USERS.items():
        assert services[name].get("user") == user, f"{name}: keep the image's own user {user!r}"


@pytest.mark.parametrize("name", sorted(set(PYTHON_SERVICES) | set(IMAGE_USERS)))
def test_containers_hold_no_capability_and_cannot_gain_privileges(name: str) -> None:
    service = compose()["services"][name]
    assert service.get("cap_drop") == ["ALL"], f"{name}: cap_drop: [ALL]"
    assert not service.get("cap_add"), f"{name} adds capabilities {service['cap_add']}"
    options = service.get("security_opt") or []
    assert any(option.replace("=", ":") in ("no-new-privileges:true", "no-new-privileges")
               for option in options), f"{name}: security_opt: [no-new-privileges:true]"
    # The sandbox gets no namespaces in a default container; the answer is not to widen it.
    for option in options:
        assert "unconfined" not in option, f"{name} turns off a confinement: {option}"
    assert not service.get("privileged"), f"{name} is privileged"
    assert not service.get("devices"), f"{name} is handed devices"
    for setting in ("pid", "ipc", "network_mode", "userns_mode", "cgroup", "uts"):
        assert service.get(setting) != "host", f"{name} shares the host's {setting}"


@pytest.mark.parametrize("name", PYTHON_SERVICES)
def test_python_services_have_a_read_only_root_and_a_tmp_tmpfs(name: str) -> None:
    service = compose()["services"][name]
    why = " (it starts sandbox children that run LLM-written code)" if name in SANDBOX_HOSTS else ""
    assert service.get("read_only") is True, f"{name}: set read_only: true{why}"
    assert "/tmp" in tmpfs_targets(service), f"{name}: mount a tmpfs on /tmp"


def test_the_sandbox_hosts_are_among_the_read_only_services() -> None:
    assert set(SANDBOX_HOSTS) <= set(PYTHON_SERVICES)
    assert {"restructurer", "trainer", "simulator"} <= set(SANDBOX_HOSTS)


@pytest.mark.parametrize("name", PYTHON_SERVICES)
def test_what_a_service_writes_lies_on_a_tmpfs_or_a_volume(name: str) -> None:
    service = compose()["services"][name]
    env = environment(service)
    writable = tmpfs_targets(service) + writable_volume_targets(service)
    for setting in ("HOME", "TMPDIR", "XDG_CACHE_HOME"):
        assert is_under(env.get(setting, ""), "/tmp"), f"{name}: set {setting} under /tmp"
    for setting in WRITTEN_PATHS:
        if setting in env:
            assert any(is_under(env[setting], target) for target in writable), (
                f"{name}: {setting}={env[setting]} is on the read-only root file system")


def test_built_services_run_as_their_images_user() -> None:
    # The uid a Dockerfile creates owns its volume's directory, which a new volume copies.
    services = compose()["services"]
    for name, target in BUILT.items():
        assert numeric_user(services[name]["user"]) == numeric_user(
            dockerfile_user(target) or ""), f"{name}: user differs from target {target}'s USER"


#: What may follow an image's final USER: settings, none of which writes to the image.
_AFTER_USER = {"ENV", "EXPOSE", "VOLUME", "HEALTHCHECK", "CMD", "ENTRYPOINT", "LABEL",
               "STOPSIGNAL", "ARG"}


@pytest.mark.parametrize("dockerfile", sorted(set(BUILT.values())))
def test_each_image_ends_as_a_fixed_non_root_user(dockerfile: str) -> None:
    instructions = dockerfile_instructions(dockerfile)
    keywords = [keyword for keyword, _ in instructions]
    assert "USER" in keywords, f"{dockerfile} has no USER: its processes would run as root"
    last = len(keywords) - 1 - keywords[::-1].index("USER")
    assert set(keywords[last + 1:]) <= _AFTER_USER, (
        f"{dockerfile}: only settings may follow the final USER, not {keywords[last + 1:]}")
    ids = numeric_user(instructions[last][1])
    assert ids, f"{dockerfile}: USER {instructions[last][1]} must be a numeric uid:gid"
    uid, gid = ids
    assert uid != 0 and gid != 0, f"{dockerfile} ends as root"
    runs = " ".join(arguments for keyword, arguments in instructions[:last] if keyword == "RUN")
    assert f"groupadd --gid {gid} " in runs, f"{dockerfile}: create the group {gid}"
    assert f"useradd --uid {uid} --gid {gid} " in runs, f"{dockerfile}: create the user {uid}"


def _volumes(instructions: list[tuple[str, str]]) -> list[str]:
    paths: list[str] = []
    for keyword, arguments in instructions:
        if keyword == "VOLUME":
            paths += json.loads(arguments) if arguments.startswith("[") else arguments.split()
    return paths


def _chowned(run: str) -> list[str]:
    """The paths a RUN command chowns (`chown [-R] owner path...`)."""
    tokens, paths = shlex.split(run), []
    for at, token in enumerate(tokens):
        if token != "chown":
            continue
        rest = list(tokens[at + 1:])
        while rest and rest[0].startswith("-"):
            rest.pop(0)
        for path in rest[1:]:
            if path in ("&&", "||", ";", "|"):
                break
            paths.append(path.rstrip(";"))
    return paths


@pytest.mark.parametrize("dockerfile", sorted(set(BUILT.values())))
def test_images_give_their_user_nothing_to_write_but_volumes_and_tmp(dockerfile: str) -> None:
    env = dockerfile_env(dockerfile)
    for setting in ("HOME", "TMPDIR", "XDG_CACHE_HOME"):
        assert is_under(env.get(setting, ""), "/tmp"), f"{dockerfile}: ENV {setting} under /tmp"
    instructions = dockerfile_instructions(dockerfile)
    volumes = _volumes(instructions)
    for keyword, arguments in instructions:
        if keyword == "RUN":
            for path in _chowned(arguments):
                assert any(is_under(path, volume) for volume in volumes), (
                    f"{dockerfile} hands {path} to its user outside a VOLUME")
        assert not (keyword == "RUN" and "chmod" in arguments and "777" in arguments), (
            f"{dockerfile}: a world-writable path in the image: {arguments}")


# --- the test override (deploy/compose.test.yml): all traffic on the host's loopback ---------


def test_the_test_override_puts_every_started_service_on_the_hosts_loopback() -> None:
    base, override = compose()["services"], compose_test_override()["services"]
    assert set(override) == set(base), "the override names every service"
    ports: dict[str, int] = {}
    for name, service in override.items():
        assert service.get("network_mode") == "host", f"{name}: no container network"
        env = environment(service)
        for setting, value in env.items():
            if setting.endswith("_HOST"):
                assert value == "127.0.0.1", f"{name}: {setting}={value} listens beyond loopback"
            if setting.endswith("_PORT"):
                ports[setting] = int(value)
            if "://" in value:
                assert "@127.0.0.1:" in value or "://127.0.0.1:" in value, f"{name}: {value}"
    # Distinct, and none of a local stack's defaults (interpret up uses 8000, 8001, 8010, 6379).
    assert len(set(ports.values())) == len(ports), ports
    assert not set(ports.values()) & {8000, 8001, 8010, 6379, 5432}, ports
    # Every service is part of the test stack, none left out behind a profile.
    assert not [name for name, service in override.items() if service.get("profiles")]


def test_the_test_override_builds_the_same_targets_from_the_local_base_image() -> None:
    base, override = compose()["services"], compose_test_override()["services"]
    for name in BUILT:
        build = override[name]["build"]
        assert build["target"] == base[name]["build"]["target"], name
        assert build["network"] == "host" and "BASE_IMAGE" in build["args"], name
