"""The launcher's restart backoff and its "failing" verdict, on a clock of our own."""

from __future__ import annotations

from interpretrt.launcher.children import describe_exit
from interpretrt.launcher.supervision import CrashHistory, RestartPolicy

POLICY = RestartPolicy(initial_s=1, max_s=30, reset_after_s=60, failing_crashes=5,
                       failing_window_s=120)


def test_the_wait_doubles_per_crash_up_to_the_cap() -> None:
    history = CrashHistory(RestartPolicy(failing_crashes=100))
    delays = [history.record(now=i * 1000.0, uptime_s=5) for i in range(7)]
    assert delays == [1, 2, 4, 8, 16, 30, 30]
    assert not history.failing  # spread over hours: never 5 within 2 minutes


def test_a_minute_up_starts_the_backoff_again() -> None:
    history = CrashHistory(POLICY)
    assert [history.record(now, uptime_s=2) for now in (0, 10, 20)] == [1, 2, 4]
    assert history.record(now=200, uptime_s=61) == 1


def test_five_crashes_within_two_minutes_is_failing_and_retried_at_the_cap() -> None:
    history = CrashHistory(POLICY)
    delays = [history.record(now, uptime_s=1) for now in (0, 3, 7, 13, 25)]
    assert delays[:4] == [1, 2, 4, 8]
    assert history.failing and delays[4] == 30
    assert history.record(now=60, uptime_s=1) == 30
    # long after the burst fewer than 5 crashes are left in the window: not failing, though the
    # wait stays at the cap until the child has stayed up a minute
    assert history.record(now=400, uptime_s=1) == 30
    assert not history.failing
    assert history.record(now=500, uptime_s=70) == 1


def test_exits_are_described_for_people() -> None:
    assert describe_exit(-9) == "signal SIGKILL"
    assert describe_exit(3) == "exit code 3"
