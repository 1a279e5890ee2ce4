"""How long a test drive keeps a person waiting: plain `POST /v1/rollouts` against the streamed
`POST /v1/rollouts/stream` on a real simulator process, for a teacher and a policy artefact (in
its sandbox). Prints the time to the whole answer of each, their ratio (the baseline is the plain
route, measured in the same run, alternating, best of 3) and the time to the first streamed state.

    PYTHONPATH=. .venv/bin/python -m tests.simulator.stream_timing
"""

from __future__ import annotations

import base64
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from tests.simulator.conftest import simulator_service

ROUNDS = 3


def _plain(base: str, body: dict[str, Any]) -> float:
    began = time.perf_counter()
    httpx.post(base + "/v1/rollouts", json=body, timeout=300).raise_for_status()
    return time.perf_counter() - began


def _streamed(base: str, body: dict[str, Any]) -> tuple[float, float]:
    began = time.perf_counter()
    first = float("nan")
    with httpx.stream("POST", base + "/v1/rollouts/stream", json=body, timeout=300) as response:
        for line in response.iter_lines():
            if first != first and '"type":"step"' in line:  # the first state (nan until then)
                first = time.perf_counter() - began
    return time.perf_counter() - began, first


def main() -> None:
    from tests.simulator.policies import small_mlp_artifact

    with simulator_service(Path(tempfile.mkdtemp())) as service:
        base = service.url
        artifact = base64.b64encode(small_mlp_artifact()).decode()
        for name, policy in (("teacher", {"teacher": "expert"}),
                             ("artefact", {"artifact": artifact})):
            body = {"policy": policy, "track_seed": 0, "max_steps": 1000, "start": {"tile": 22}}
            warm = httpx.post(base + "/v1/rollouts", json=body, timeout=300).json()
            plain, streamed, first = [], [], []
            for _ in range(ROUNDS):
                plain.append(_plain(base, body))
                total, arrived = _streamed(base, body)
                streamed.append(total)
                first.append(arrived)
            print(f"{name} ({warm['steps']} steps): plain {min(plain):.2f} s, streamed "
                  f"{min(streamed):.2f} s, ratio {min(streamed) / min(plain):.3f}; first state "
                  f"after {min(first):.3f} s (runs: plain {[round(x, 2) for x in plain]}, "
                  f"streamed {[round(x, 2) for x in streamed]})")


if __name__ == "__main__":
    main()
