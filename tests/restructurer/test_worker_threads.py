"""What a threads-pool restructure worker shares between its jobs is safe to share (issue #14):
the result cache, the same prompt sent by several threads at once, and the start of the sandbox's
fork server while other threads read their settings from the environment."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from interpretrt.bench.llm_loopback import SlowChatServer, valid_reply
from interpretrt.restructurer.cache import ResultCache
from interpretrt.restructurer.pipeline import restructure
from interpretrt.restructurer.settings import LLMSettings

THREADS = 8


def test_threads_read_and_write_the_cache_at_once(tmp_path: Path) -> None:
    cache = ResultCache(tmp_path)
    start = threading.Barrier(THREADS)

    def work(index: int) -> list[dict[str, object] | None]:
        start.wait()
        seen = []
        for n in range(15):
            cache.put("shared", "openai", "m", {"writer": index, "n": n})
            cache.put(f"own-{index}-{n}", "openai", "m", {"writer": index, "n": n})
            seen.append(cache.get("shared"))
        return seen

    with ThreadPoolExecutor(THREADS) as pool:
        results = list(pool.map(work, range(THREADS)))
    # every read of the contended key saw a whole value some thread wrote
    assert all(value is not None and set(value) == {"writer", "n"}
               for seen in results for value in seen)
    assert len(cache) == 1 + THREADS * 15
    assert cache.get(f"own-{THREADS - 1}-14") == {"writer": THREADS - 1, "n": 14}


def test_the_same_prompt_from_several_threads_is_asked_once(tmp_path: Path) -> None:
    """Threads that miss the cache on the same key together wait for the first one's answer;
    the LLM holds each call long enough that they all arrive while the first is out."""
    start = threading.Barrier(4)
    with SlowChatServer(1.0, valid_reply()) as llm:
        settings = LLMSettings(provider="openai", base_url=llm.base_url, model="m",
                               api_key="k", cache_dir=tmp_path, max_retries=0)  # type: ignore[arg-type]

        def ask(_: int) -> tuple[bool, str]:
            start.wait()
            result = restructure(["stay in the middle"], settings=settings)
            return result.cached, result.structure.code

        with ThreadPoolExecutor(4) as pool:
            answers = list(pool.map(ask, range(4)))
    assert llm.requests == 1
    assert sorted(cached for cached, _ in answers) == [False, True, True, True]
    assert len({code for _, code in answers}) == 1


def test_different_prompts_from_several_threads_are_asked_together(tmp_path: Path) -> None:
    with SlowChatServer(30.0, valid_reply(), release_at_in_flight=3) as llm:
        settings = LLMSettings(provider="openai", base_url=llm.base_url, model="m",
                               api_key="k", cache_dir=tmp_path, max_retries=0)  # type: ignore[arg-type]
        with ThreadPoolExecutor(3) as pool:
            results = list(pool.map(
                lambda n: restructure([f"never faster than {50 + n}"], settings=settings),
                range(3)))
    assert llm.max_in_flight == 3 and llm.requests == 3
    assert all(result.report.ok and not result.cached for result in results)


FORK_SERVER_SCRIPT = '''
import json, os, threading
from interpretrt.policy.sandbox import run_sandboxed
from tests.policy import tasks
if __name__ == "__main__":
    misses, stop = [], threading.Event()
    def read_settings():
        while not stop.is_set():
            if os.environ.get("INTERPRET_STORE_TOKEN") != "SECRET-77":
                misses.append(1)
    reader = threading.Thread(target=read_settings)
    reader.start()
    try:
        children = [run_sandboxed(tasks.environment_names, result=list) for _ in range(3)]
    finally:
        stop.set()
        reader.join()
    print(json.dumps({"misses": len(misses),
                      "child_has_it": any("INTERPRET_STORE_TOKEN" in c for c in children)}))
'''


def test_starting_the_fork_server_hides_nothing_from_the_other_threads(tmp_path: Path) -> None:
    """The fork server gets a narrow environment without this process's `os.environ` ever
    being narrowed: a thread reading its settings meanwhile always finds them."""
    script = tmp_path / "reader.py"
    script.write_text(FORK_SERVER_SCRIPT)
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=180, cwd=root,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(root), os.environ.get("PYTHONPATH", "")]),
                               "INTERPRET_STORE_TOKEN": "SECRET-77"})
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report == {"misses": 0, "child_has_it": False}


def test_structure_checks_run_at_most_one_per_core_at_once(tmp_path: Path) -> None:
    """The LLM calls of a worker's threads overlap; their checks (CPU work that times a batch)
    queue for the cores, so that a sound structure never looks too slow because twenty were
    checked at once."""
    from interpretrt.policy.checks import check_structure

    cores = len(os.sched_getaffinity(0))
    running, most = [0], [0]
    lock = threading.Lock()

    def counted_check(code: str) -> object:
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        try:
            return check_structure(code)
        finally:
            with lock:
                running[0] -= 1

    start = threading.Barrier(cores + 3)

    def work(n: int) -> bool:
        start.wait()
        result = restructure([f"never faster than {60 + n}"], "offline", use_cache=False,
                             settings=LLMSettings(cache_dir=tmp_path), checker=counted_check)
        return bool(result.report.ok)

    with ThreadPoolExecutor(cores + 3) as pool:
        assert all(pool.map(work, range(cores + 3)))
    assert 1 <= most[0] <= cores
