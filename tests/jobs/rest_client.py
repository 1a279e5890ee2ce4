"""A participant and an experimenter talking to the gateway's public REST API (httpx).

The same helpers drive a local `interpret up` stack or a compose stack given by its base URL.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import httpx

API = "/api/v1"


@dataclass
class Experimenter:
    base_url: str
    key: str

    def _headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.key}"}

    def create_study(self, name: str) -> dict[str, Any]:
        response = httpx.post(f"{self.base_url}{API}/studies", json={"name": name},
                              headers=self._headers(), timeout=30)
        response.raise_for_status()
        return response.json()

    def enrol(self, study_id: int, condition: str) -> dict[str, Any]:
        response = httpx.post(f"{self.base_url}{API}/studies/{study_id}/participants",
                              json={"condition": condition}, headers=self._headers(), timeout=30)
        response.raise_for_status()
        return response.json()


class Participant:
    """One participant's session: joined with the join code, then every call with its token."""

    def __init__(self, base_url: str, join_code: str) -> None:
        joined = httpx.post(f"{base_url}{API}/join", json={"join_code": join_code}, timeout=30)
        joined.raise_for_status()
        body = joined.json()
        self.id: int = body["participant_id"]
        self.condition: str = body["condition"]
        self.http = httpx.Client(base_url=f"{base_url}{API}", timeout=30,
                                 headers={"Authorization": f"Bearer {body['token']}"})

    def upload_demonstration(self, npz: bytes) -> dict[str, Any]:
        response = self.http.post("/demonstrations", content=npz,
                                  headers={"Content-Type": "application/octet-stream"})
        response.raise_for_status()
        return response.json()

    def instruct(self, text: str) -> None:
        self.http.post("/instructions", json={"text": text}).raise_for_status()

    def train_and_test(self) -> dict[str, Any]:
        response = self.http.post("/train-and-test", json={})
        response.raise_for_status()
        return response.json()

    def job(self, job_id: str) -> httpx.Response:
        return self.http.get(f"/jobs/{job_id}")

    def wait_job(self, job_id: str, timeout_s: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            response = self.job(job_id)
            response.raise_for_status()
            job = response.json()
            if job["state"] in ("succeeded", "failed"):
                return job
            time.sleep(0.5)
        raise AssertionError(f"job {job_id} of participant {self.id} unfinished after "
                             f"{timeout_s:.0f} s: {self.job(job_id).json()}")

    def history(self) -> list[dict[str, Any]]:
        response = self.http.get("/history")
        response.raise_for_status()
        return response.json()

    def close(self) -> None:
        self.http.close()
