"""The untrained fixed structure drives on a real track; the CLI prints and exits right."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from interpretrt.restructurer.offline import OfflineRestructurer
from tests.restructurer.chat_server import ChatServer, Reply


def _short_rollout(code: str) -> dict:
    from interpretrt.carracing.rollout import rollout
    from interpretrt.policy.runtime import as_batch_policy, load_structure

    policy = as_batch_policy(load_structure(code))
    trajectory = rollout(policy, track_seed=3, max_steps=150)
    return dict(trajectory.metrics)


@pytest.mark.slow
def test_untrained_fixed_structure_drives_forward() -> None:
    from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed

    code = OfflineRestructurer(use_embedding=False).restructure([]).code
    metrics = run_sandboxed(_short_rollout, code, result=Any,
                            limits=SandboxLimits(wall_seconds=120))
    assert metrics["progress"] > 60, metrics  # 150 steps = 6 s of driving
    assert metrics["off_track_s"] == 0.0, metrics


def _cli(*args: str, tmp_path: Path, **extra: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, INTERPRET_LLM_CACHE_DIR=str(tmp_path), INTERPRET_LLM_PROVIDER="offline",
               **extra)
    command = [sys.executable, "-c", "from interpretrt.cli.main import main; main()", *args]
    return subprocess.run(command,
                          capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.slow
def test_cli_json_reports_sections_unmapped_and_verdict(tmp_path: Path) -> None:
    done = _cli("restructure", "slow down before turns", "play jazz", "--json", tmp_path=tmp_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["ok"] is True and out["structure"]["unmapped"] == ["play jazz"]
    assert "class RacecarPolicy" in out["structure"]["code"]


def test_cli_refuses_an_unknown_provider(tmp_path: Path) -> None:
    done = _cli("restructure", "x", "--provider", "gpt", tmp_path=tmp_path)
    assert done.returncode != 0 and "offline" in done.stderr


def test_cli_exits_non_zero_when_the_structure_is_refused(tmp_path: Path) -> None:
    bad = "[Code]\n```py\nimport os\nimport torch\nfrom torch import nn\n```\n"
    with ChatServer([Reply(text=bad)]) as server:
        done = _cli("restructure", "--provider", "openai", "stay in the middle",
                    tmp_path=tmp_path, INTERPRET_LLM_BASE_URL=server.base_url,
                    INTERPRET_LLM_BACKOFF_S="0", INTERPRET_LLM_TIMEOUT_S="10")
    assert done.returncode == 1
    assert "Refused" in done.stdout and "after 3 tries" in " ".join(done.stdout.split())
    assert len(server.requests) == 3
