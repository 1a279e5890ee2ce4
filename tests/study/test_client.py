"""What the simulated participants retry, and how a failed step reads."""

from __future__ import annotations

from interpretrt.study_simulation.client import StepFailed, server_side


def test_a_failed_step_names_who_where_and_what_the_server_said() -> None:
    failure = StepFailed("S07-gamer (participant 7, interpret)", "teaching, trial 2",
                         "POST /api/v1/train-and-test: a job is running", 409, "job_active")
    assert str(failure) == ("S07-gamer (participant 7, interpret): teaching, trial 2: 409 "
                            "job_active: POST /api/v1/train-and-test: a job is running")


def test_only_the_servers_own_failures_are_retried() -> None:
    def failure(status: int | None, message: str = "x") -> StepFailed:
        return StepFailed("P", "step", message, status, "code")

    assert server_side(failure(None)) and server_side(failure(503)) and server_side(failure(502))
    assert not server_side(failure(409)) and not server_side(failure(422, "start: too far"))
    assert server_side(failure(422, "policy: The sandboxed process stopped with exit code 0"))
