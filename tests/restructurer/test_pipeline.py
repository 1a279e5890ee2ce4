"""The restructure pipeline: offline end to end, the openai repair loop, the cache."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import pytest

from interpretrt.restructurer.cache import ResultCache, cache_key
from interpretrt.restructurer.errors import RestructureFailed
from interpretrt.restructurer.offline import OfflineRestructurer
from interpretrt.restructurer.pipeline import restructure
from interpretrt.restructurer.settings import LLMSettings
from tests.restructurer.cache_writer import write_many
from tests.restructurer.chat_server import ChatServer, Reply
from tests.restructurer.conftest import loopback_settings

BAD_IMPORT = "[Code]\n```py\nimport os\nimport torch\nfrom torch import nn\n```\n"
NO_CODE = "I think the car should drive carefully."


def good_reply() -> str:
    return OfflineRestructurer(use_embedding=False).restructure(["stay in the middle"]).to_reply()


def test_offline_pipeline_gives_a_checked_structure(tmp_path: Path) -> None:
    settings = LLMSettings(cache_dir=tmp_path)
    result = restructure(["slow down before turns", "stay in the middle"], settings=settings)
    assert result.report.ok and not result.cached and result.attempts == 1
    assert result.structure.provider == "offline"
    assert result.report.params_without_grad == []
    again = restructure(["slow down before turns", "stay in the middle"], settings=settings)
    assert again.cached and again.structure.code == result.structure.code
    assert again.report.ok


def test_the_cache_lives_in_the_user_cache_folder_not_the_working_directory(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("INTERPRET_LLM_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    workdir = tmp_path / "somewhere"
    workdir.mkdir()
    monkeypatch.chdir(workdir)
    settings = LLMSettings(_env_file=None)  # type: ignore[call-arg]
    assert settings.cache_path == tmp_path / "xdg" / "interpret" / "restructurer"
    restructure(["stay in the middle"], "offline", settings=settings)
    assert list(workdir.iterdir()) == []  # nothing written where the command ran
    assert len(ResultCache(settings.cache_path)) == 1
    # a relative XDG_CACHE_HOME is ignored (as the spec says) for the home folder's .cache
    monkeypatch.setenv("XDG_CACHE_HOME", "relative")
    assert LLMSettings(_env_file=None).cache_path == (  # type: ignore[call-arg]
        Path.home() / ".cache" / "interpret" / "restructurer")
    # the setting wins, with ~ expanded
    assert LLMSettings(cache_dir=Path("~/c")).cache_path == Path.home() / "c"


@pytest.mark.parametrize("instructions", [[], ["steer smoothly"], ["brake before sharp corners"],
                                          ["Desired speed is 70.", "never faster than 80"],
                                          ["never go faster than 50", "slow down at corners"],
                                          ["look further ahead", "recover from the grass",
                                           "go as fast as you can"],
                                          ["stay in the middle of the road",
                                           "slow down before sharp corners",
                                           "go fast on the straights"]])
def test_each_component_passes_the_structure_check(instructions: list[str],
                                                   tmp_path: Path) -> None:
    result = restructure(instructions, "offline", settings=LLMSettings(cache_dir=tmp_path),
                         use_cache=False)
    assert result.report.ok, result.report.error
    assert result.report.params_without_grad == []
    assert result.report.warnings == []


def test_openai_success_streams_and_keeps_the_audit(tmp_path: Path) -> None:
    seen: list[int] = []
    with ChatServer([Reply(text=good_reply())]) as server:
        result = restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path),
                             progress=seen.append)
    assert result.report.ok and result.attempts == 1
    assert result.structure.provider == "openai" and result.structure.model == "loopback-model"
    assert result.structure.instructions == ["stay in the middle"]
    assert seen and seen[-1] == len(good_reply())
    assert result.audit[0]["http"][0]["request"]["messages"][-1]["content"].count(
        "* stay in the middle") == 1


def test_repair_loop_sends_the_error_back(tmp_path: Path) -> None:
    with ChatServer([Reply(text=BAD_IMPORT), Reply(text=good_reply())]) as server:
        result = restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path))
    assert result.attempts == 2 and result.report.ok
    repair = server.requests[1]["messages"]
    assert repair[-2] == {"role": "assistant", "content": BAD_IMPORT}
    assert repair[-1]["role"] == "user" and "os" in repair[-1]["content"]


def test_repair_loop_gives_up_after_two_repairs(tmp_path: Path) -> None:
    with ChatServer([Reply(text=NO_CODE)]) as server, pytest.raises(RestructureFailed) as info:
        restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path))
    assert len(server.requests) == 3 and info.value.attempts == 3
    message = str(info.value)
    assert message.startswith("The language model did not produce a usable policy after 3 tries")
    assert "[Code]" in message and message.count("\n") == 0 and message.endswith(".")


def test_provider_failure_is_one_clear_sentence(tmp_path: Path) -> None:
    with ChatServer([Reply(status=401)]) as server, pytest.raises(
            RestructureFailed, match="INTERPRET_LLM_API_KEY"):
        restructure(["x"], settings=loopback_settings(server, tmp_path))


def test_openai_result_is_cached_by_prompt(tmp_path: Path) -> None:
    with ChatServer([Reply(text=good_reply())]) as server:
        settings = loopback_settings(server, tmp_path)
        first = restructure(["stay in the middle"], settings=settings)
        second = restructure(["stay in the middle"], settings=settings)
        third = restructure(["go fast"], settings=settings)
    assert not first.cached and second.cached and not third.cached
    assert len(server.requests) == 2


def test_cache_key_depends_on_provider_model_and_prompt() -> None:
    keys = {cache_key("openai", "m", ["a"]), cache_key("openai", "m2", ["a"]),
            cache_key("offline", "m", ["a"]), cache_key("openai", "m", ["b"])}
    assert len(keys) == 4 and cache_key("openai", "m", ["a"]) == cache_key("openai", "m", ["a"])


def test_cache_is_safe_for_concurrent_processes(tmp_path: Path) -> None:
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=write_many, args=(str(tmp_path), i)) for i in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(30)
        assert p.exitcode == 0
    cache = ResultCache(tmp_path)
    assert len(cache) == 80 and cache.get("k3-19") == {"index": 3, "n": 19}
    assert cache.get("missing") is None
