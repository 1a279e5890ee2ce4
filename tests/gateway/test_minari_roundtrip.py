"""The demonstrations zip as a Minari dataset one can act on, through the real store and gateway:
teacher drives uploaded, the zip downloaded (over HTTP, and with `interpret export` run as a
subprocess), loaded with `minari.load_dataset`, the environment recovered from it, and every
episode replayed from its own seed and options against the dataset's observations, rewards and
ends. The comparisons are exact: the replay runs the same code on the same machine, and the
environment is deterministic for a track seed, a start and the actions.
"""

from __future__ import annotations

import io
import json
import math
import os
import socket
import subprocess
import sys
import threading
import uuid
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.sync.client import ClientConnection, connect

from interpretrt.carracing import ENV_ID
from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.teachers import drive_demonstration
from interpretrt.demonstration import Demonstration
from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System
from tests.support.factories import demonstration as random_demonstration

minari = pytest.importorskip("minari")
pytest.importorskip("PIL")  # Minari's arrow storage imports Pillow

OCTET = {"Content-Type": "application/octet-stream"}
INTERPRET = str(Path(sys.executable).with_name("interpret"))


@pytest.fixture(scope="module")
def drives(system: System, experimenter: httpx.Client) -> Iterator[dict[str, Any]]:
    """A study with one participant and three uploads: an expert's whole lap from the nominal
    start (it ends terminated), a partial teacher's 120 steps from an odd start (the driver
    stopped: truncated), set aside, and random numbers the environment cannot reproduce."""
    study = experimenter.post("/studies", json={"name": f"minari-{uuid.uuid4().hex[:8]}"}).json()
    factory = ParticipantFactory(system, experimenter, study["id"])
    participant = factory("baseline")
    odd_start = StartConfig(tile=40, lateral_offset=0.07, heading_offset=-0.1, speed=27.5)
    demos = {"lap": drive_demonstration("expert", 0, seed=0),
             "short": drive_demonstration("partial", 0, odd_start, seed=3, max_steps=120),
             "random": random_demonstration(25, seed=5)}
    ids = {}
    for name, demo in demos.items():
        response = participant.post("/demonstrations", content=demo.to_npz(), headers=OCTET)
        assert response.status_code == 201, response.text
        ids[response.json()["id"]] = name
    short = next(i for i, name in ids.items() if name == "short")
    assert participant.patch(f"/demonstrations/{short}", json={"used": False}).status_code == 200
    yield {"study_id": study["id"], "demos": demos, "names": ids}
    factory.close()


def _load(zip_bytes: bytes, folder: Path, study_id: int, monkeypatch: pytest.MonkeyPatch) -> Any:
    zipfile.ZipFile(io.BytesIO(zip_bytes)).extractall(folder)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(folder))
    return minari.load_dataset(f"interpretrt/study-{study_id}-v0")


def _episodes(dataset: Any, names: dict[int, str]) -> dict[str, tuple[Any, dict[str, Any]]]:
    metadata = dataset.storage.get_episode_metadata(dataset.episode_indices)
    return {names[meta["interpretrt"]["demonstration_id"]]: (episode, meta)
            for episode, meta in zip(dataset.iterate_episodes(), metadata, strict=True)}


def _replay(env: Any, episode: Any, meta: dict[str, Any]) -> dict[str, np.ndarray]:
    """Drive the episode's actions in `env` from its seed and options, as a dataset user would."""
    observation, _ = env.reset(seed=meta["seed"], options=meta["options"])
    tiles, indicators = [observation["tiles"]], [observation["indicators"]]
    rewards, terminations, truncations = [], [], []
    for action in episode.actions:
        observation, reward, terminated, truncated, _ = env.step(action)
        tiles.append(observation["tiles"])
        indicators.append(observation["indicators"])
        rewards.append(reward)
        terminations.append(terminated)
        truncations.append(truncated)
    return {"tiles": np.stack(tiles), "indicators": np.stack(indicators),
            "rewards": np.asarray(rewards), "terminations": np.asarray(terminations),
            "truncations": np.asarray(truncations)}


def _assert_replay_matches(env: Any, episode: Any, meta: dict[str, Any]) -> dict[str, Any]:
    """Replay the episode in `env` and compare, exactly, with what the dataset holds."""
    replayed = _replay(env, episode, meta)
    for key in ("tiles", "indicators"):
        np.testing.assert_array_equal(replayed[key], episode.observations[key], key)
    np.testing.assert_array_equal(replayed["rewards"], episode.rewards)
    np.testing.assert_array_equal(replayed["terminations"], episode.terminations)
    return replayed


def test_minari_recovers_the_env_and_a_replay_matches_the_dataset(
        experimenter: httpx.Client, drives: dict[str, Any], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    study_id = drives["study_id"]
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    assert response.status_code == 200, response.text
    dataset = _load(response.content, tmp_path, study_id, monkeypatch)
    assert dataset.total_episodes == 3
    assert (dataset.env_spec.id, dataset.env_spec.max_episode_steps) == (ENV_ID, 1000)
    env = dataset.recover_environment()
    try:
        assert env.spec.id == ENV_ID and env.spec.max_episode_steps == 1000
        assert type(env.unwrapped).__name__ == "StructuredCarRacing"
        episodes = _episodes(dataset, drives["names"])
        for name in ("lap", "short"):
            episode, meta = episodes[name]
            original: Demonstration = drives["demos"][name]
            assert meta["seed"] == original.track_seed
            assert StartConfig.from_dict(meta["options"]) == original.start
            assert meta["interpretrt"]["replay"] == {"reproduced": True,
                                                    "steps": len(original),
                                                    "max_observation_difference": 0.0,
                                                    "problem": None}
            steps = len(original)
            np.testing.assert_array_equal(episode.observations["tiles"][:steps], original.tiles)
            np.testing.assert_array_equal(episode.actions, original.actions)
            replayed = _assert_replay_matches(env, episode, meta)
            # The stored end flags are the environment's, except that a drive the driver stopped
            # is truncated at its last step (the environment would have gone on).
            assert not replayed["truncations"].any()
            assert episode.truncations.tolist() == [False] * (steps - 1) + [name == "short"]
            # The last observation is the one after the final action, not the last one repeated.
            assert not np.array_equal(episode.observations["tiles"][-1],
                                      episode.observations["tiles"][-2])
        lap, _ = episodes["lap"]
        metrics = drives["demos"]["lap"].metrics
        assert metrics["completed"] and lap.terminations[-1]
        # The rewards add up to the lap's progress less the 0.1 charged per step.
        assert lap.rewards.sum() == pytest.approx(metrics["progress"] - 0.1 * len(lap.actions))
    finally:
        env.close()


def test_a_recording_the_env_cannot_reproduce_is_marked(
        experimenter: httpx.Client, drives: dict[str, Any], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Random observations: the dataset keeps them (they are what was trained on), says the
    replay differs, and still carries the environment's rewards for the recorded actions."""
    study_id = drives["study_id"]
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    episode, meta = _episodes(_load(response.content, tmp_path, study_id, monkeypatch),
                              drives["names"])["random"]
    original = drives["demos"]["random"]
    replay = meta["interpretrt"]["replay"]
    assert replay["reproduced"] is False and replay["steps"] == len(original)
    assert replay["max_observation_difference"] > 0.1
    np.testing.assert_array_equal(episode.observations["indicators"][:-1], original.indicators)
    assert np.isfinite(episode.rewards).all() and (episode.rewards != 0).any()
    assert episode.truncations[-1] and not episode.terminations.any()


def test_actions_the_env_cannot_take_get_nan_rewards(
        system: System, experimenter: httpx.Client, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Uploads the environment cannot replay to their end do not break the export. One longer
    than any episode (1100 steps; the env ends one by step 1000): the replay stops where the env
    ended it and the rewards after are NaN. One starting on tile 5000 of a 319-tile track: the
    env cannot start it, every reward is NaN, and the episode says why."""
    study_id = experimenter.post("/studies", json={"name": f"minari-odd-{uuid.uuid4().hex[:8]}"}
                                 ).json()["id"]
    random = random_demonstration(30, seed=9)
    off_track = Demonstration(track_seed=0, start=StartConfig(tile=5000), tiles=random.tiles,
                              indicators=random.indicators, actions=random.actions,
                              source="teacher:test")
    factory = ParticipantFactory(system, experimenter, study_id)
    try:
        participant = factory("baseline")
        for demo in (random_demonstration(1100, seed=8), off_track):
            upload = participant.post("/demonstrations", headers=OCTET, content=demo.to_npz())
            assert upload.status_code == 201, upload.text
    finally:
        factory.close()
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    assert response.status_code == 200, response.text
    dataset = _load(response.content, tmp_path, study_id, monkeypatch)
    (long_meta, odd_meta) = dataset.storage.get_episode_metadata([0, 1])
    long, odd = dataset.iterate_episodes()
    steps = long_meta["interpretrt"]["replay"]["steps"]
    assert 0 < steps <= 1000 and long_meta["interpretrt"]["replay"]["reproduced"] is False
    assert len(long.rewards) == 1100 and np.isfinite(long.rewards[:steps]).all()
    assert np.isnan(long.rewards[steps:]).all()
    assert long.truncations[-1] and not long.terminations.any()
    replay = odd_meta["interpretrt"]["replay"]
    assert (replay["reproduced"], replay["steps"], replay["max_observation_difference"]) == \
        (False, 0, None)
    assert "cannot start" in replay["problem"] and "'tile'" in replay["problem"]
    assert np.isnan(odd.rewards).all() and odd.truncations[-1]
    np.testing.assert_array_equal(odd.observations["tiles"][:-1], off_track.tiles)


def _drive(ws: ClientConnection, steps: int, phase: float) -> None:
    for step in range(steps):
        action = [0.3 * math.sin(step / 7 + phase), 0.4, 0.0]
        ws.send(json.dumps({"type": "action", "action": action}))
        assert json.loads(ws.recv(timeout=30))["type"] == "state"


@pytest.mark.slow
def test_live_drives_reproduce(system: System, simulator: str, experimenter: httpx.Client,
                               tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two drives of one live session, as a person drives them through the gateway and the
    simulator (the second in the environment the first one used, after a reset), export as
    episodes the recovered environment reproduces exactly."""
    study = experimenter.post("/studies", json={"name": f"minari-live-{uuid.uuid4().hex[:8]}"})
    study_id = study.json()["id"]
    factory = ParticipantFactory(system, experimenter, study_id)
    try:
        client = factory("interpret")
        url = system.gateway_url.replace("http://", "ws://") + "/api/v1/drive"
        with connect(f"{url}?token={client.token}") as ws:  # type: ignore[attr-defined]
            ws.send(json.dumps({"type": "open",
                                "start": {"tile": 12, "speed": 25.0, "lateral_offset": 0.05}}))
            assert json.loads(ws.recv(timeout=30))["type"] == "ready"
            _drive(ws, 60, 0.0)
            ws.send(json.dumps({"type": "reset", "start": {"tile": 30, "heading_offset": 0.1}}))
            saved = json.loads(ws.recv(timeout=30))
            assert saved["type"] == "saved" and saved["stored_demonstration"]["length"] == 60
            assert json.loads(ws.recv(timeout=30))["type"] == "ready"
            _drive(ws, 40, 1.0)
            ws.send(json.dumps({"type": "stop"}))
            stopped = json.loads(ws.recv(timeout=30))
            assert stopped["stored_demonstration"]["length"] == 40, stopped
    finally:
        factory.close()
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    assert response.status_code == 200, response.text
    dataset = _load(response.content, tmp_path, study_id, monkeypatch)
    metadata = list(dataset.storage.get_episode_metadata(dataset.episode_indices))
    assert [meta["interpretrt"]["source"] for meta in metadata] == ["human", "human"]
    assert [meta["options"]["tile"] for meta in metadata] == [12, 30]
    env = dataset.recover_environment()
    try:
        for episode, meta in zip(dataset.iterate_episodes(), metadata, strict=True):
            assert meta["interpretrt"]["replay"]["reproduced"] is True, meta
            _assert_replay_matches(env, episode, meta)
            assert episode.truncations[-1] and (episode.rewards != 0).all()
    finally:
        env.close()


def _export(*args: str, url: str, key: str = EXPERIMENTER_KEY,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "200"}
    env.pop("INTERPRET_GATEWAY_EXPERIMENTER_KEY", None)
    return subprocess.run([INTERPRET, "export", *args, "--url", url, "--key", key],
                          capture_output=True, text=True, timeout=300, env=env, cwd=cwd)


def test_cli_export_downloads_the_zip(system: System, drives: dict[str, Any], tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    study_id = drives["study_id"]
    out = tmp_path / "all.zip"
    done = _export("--study", str(study_id), "--out", str(out), url=system.gateway_url)
    assert done.returncode == 0, done.stderr
    assert f"Wrote {out}" in done.stderr and out.stat().st_size > 0
    assert f"study {study_id} " in done.stderr  # the progress bar's last frame: its label
    assert not out.with_name("all.zip.part").exists()
    dataset = _load(out.read_bytes(), tmp_path / "all", study_id, monkeypatch)
    assert dataset.total_episodes == 3
    assert dataset.total_steps == sum(len(demo) for demo in drives["demos"].values())
    # --unused keeps the set-aside drive only; the default name is in the working folder.
    done = _export("--study", str(study_id), "--unused", "--no-progress",
                   url=system.gateway_url, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert f"study {study_id} " not in done.stderr
    unused = tmp_path / f"study-{study_id}-demonstrations.zip"
    dataset = _load(unused.read_bytes(), tmp_path / "unused", study_id, monkeypatch)
    assert dataset.total_steps == len(drives["demos"]["short"])
    out = tmp_path / "used.zip"
    assert _export("--study", str(study_id), "--used", "--out", str(out),
                   url=system.gateway_url).returncode == 0
    assert _load(out.read_bytes(), tmp_path / "used", study_id,
                 monkeypatch).total_episodes == 2


def test_cli_export_says_what_went_wrong(system: System, drives: dict[str, Any],
                                         tmp_path: Path) -> None:
    out = tmp_path / "x.zip"
    study = str(drives["study_id"])
    wrong_key = _export("--study", study, "--out", str(out), url=system.gateway_url,
                        key="not-the-key-at-all")
    assert wrong_key.returncode == 1
    assert "refused the experimenter key (HTTP 401" in wrong_key.stderr
    assert "--key" in wrong_key.stderr
    unknown = _export("--study", "987654", "--out", str(out), url=system.gateway_url)
    assert unknown.returncode == 1 and "has no study 987654" in unknown.stderr
    from interpretrt.launcher.ports import free_ports

    (port,) = free_ports(1)
    nobody = _export("--study", study, "--out", str(out), url=f"http://127.0.0.1:{port}")
    assert nobody.returncode == 1 and "does not answer" in nobody.stderr
    assert "interpret up" in nobody.stderr
    for result in (wrong_key, unknown, nobody):
        assert "Traceback" not in result.stderr
    assert not out.exists() and not out.with_name("x.zip.part").exists()


def test_cli_export_removes_a_download_that_broke_off(tmp_path: Path) -> None:
    """A gateway that dies mid-stream (here a socket that sends the response head and five
    bytes of a chunked body, then closes) leaves neither the zip nor its .part file."""
    server = socket.create_server(("127.0.0.1", 0))

    def serve_five_bytes() -> None:
        connection, _ = server.accept()
        with connection:
            connection.recv(65536)
            connection.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: application/zip\r\n"
                               b"Transfer-Encoding: chunked\r\n\r\n5\r\nPK\x03\x04x\r\n")

    thread = threading.Thread(target=serve_five_bytes, daemon=True)
    thread.start()
    out = tmp_path / "broken.zip"
    try:
        result = _export("--study", "1", "--out", str(out),
                         url=f"http://127.0.0.1:{server.getsockname()[1]}")
    finally:
        thread.join(timeout=30)
        server.close()
    assert result.returncode == 1, result.stderr
    assert "broke off after 5 bytes" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists() and not out.with_name("broken.zip.part").exists()
