"""The restructure pipeline: instructions in, a checked structure out.

`restructure(instructions, provider=None)` follows one path:

    cache? -> render the prompt -> ask the provider -> parse_reply -> validate_code
           -> check_structure (sandboxed dry run and probes) -> cache -> RestructureResult

With the `openai` provider a reply that fails any step is sent back with the problem appended as a
user turn, at most `max_repairs` times; then `RestructureFailed` carries one sentence an
experimenter can read. The `offline` provider is deterministic, so it is never re-asked.

`variant="feature_layer"` asks for the paper's third variant instead of a whole policy: only a
feature layer `RacecarFeatures` for the feature-engineered MLP. The openai provider gets the
feature-layer addendum, the offline provider dispatches to `features.OfflineFeatureLayer`, and
the check is `check_structure(code, kind="feature_mlp")` plus `features.feature_layer_problem`.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field, is_dataclass
from functools import partial
from typing import Any

from interpretrt.policy.errors import PolicyError
from interpretrt.policy.structure import Structure, parse_reply
from interpretrt.policy.validation import FEATURES_CLASS, POLICY_CLASS, validate_code
from interpretrt.restructurer.cache import ResultCache, cache_key
from interpretrt.restructurer.errors import ProviderError, RestructureFailed
from interpretrt.restructurer.features import (
    OfflineFeatureLayer,
    feature_layer_problem,
    feature_library_version,
)
from interpretrt.restructurer.offline import OfflineRestructurer, library_version
from interpretrt.restructurer.openai_provider import OpenAIChatProvider, Progress
from interpretrt.restructurer.prompts import build_messages, check_variant, render_repair
from interpretrt.restructurer.settings import LLMSettings

Checker = Callable[[str], Any]

#: Structure checks running at once in this process: one per core it may use. The threads of a
#: restructure worker wait on the LLM together, but a check is CPU work and measures a batch's
#: time: twenty at once on two cores made a sound structure look "too slow to train" and cost
#: an LLM call to repair (`interpret bench restructure-load`, #14).
_checking = threading.BoundedSemaphore(max(1, len(os.sched_getaffinity(0))))


@dataclass
class RestructureResult:
    """A checked structure and how it was obtained."""

    structure: Structure
    report: Any  # interpretrt.policy.checks.StructureReport
    cached: bool = False
    attempts: int = 1
    audit: list[dict[str, Any]] = field(default_factory=list)


def default_checker(variant: str = "structure") -> Checker:
    """`interpretrt.policy.checks.check_structure` (validation, sandboxed dry run, probes), with
    ``kind="feature_mlp"`` for the feature-layer variant."""
    from interpretrt.policy.checks import check_structure

    if variant == "feature_layer":
        return partial(check_structure, kind="feature_mlp")
    return check_structure


def restructure(instructions: Sequence[str], provider: str | object | None = None, *,
                settings: LLMSettings | None = None, progress: Progress | None = None,
                checker: Checker | None = None, use_cache: bool | None = None,
                variant: str = "structure") -> RestructureResult:
    """Turn instructions into a checked structure; raise `RestructureFailed` if none is found.

    ``provider`` is ``"offline"``, ``"openai"``, a provider object, or None for the settings'
    choice (``offline`` by default). ``variant`` is ``"structure"`` (a whole policy,
    `RacecarPolicy`) or ``"feature_layer"`` (only `RacecarFeatures`, for the feature-MLP).
    """
    check_variant(variant)
    settings = settings or LLMSettings()
    texts = [" ".join(t.split()) for t in instructions if t and t.strip()]
    chosen = _provider(provider, settings)
    check = checker or default_checker(variant)
    cache = ResultCache(settings.cache_path) if (
        settings.cache_enabled if use_cache is None else use_cache) else None
    if isinstance(chosen, OfflineRestructurer):
        key_prompt: Any = {"instructions": texts, "library": library_version()
                           if variant == "structure" else feature_library_version()}
        model = chosen.model
    else:
        key_prompt = build_messages(texts, settings.prompts_dir, variant)
        model = chosen.model
    # The whole-policy keys stay as they were; another variant is keyed apart from them.
    key = cache_key(chosen.provider if isinstance(chosen, OfflineRestructurer) else chosen.name,
                    model, key_prompt if variant == "structure"
                    else {"variant": variant, "prompt": key_prompt})
    # Threads of one worker sending the same prompt together: one asks, the others get its
    # cached answer.
    with cache.only_one_asks(key) if cache is not None else nullcontext():
        if cache is not None:
            hit = _from_cache(cache.get(key))
            if hit is not None:
                return hit
        if isinstance(chosen, OfflineRestructurer):
            generator = (OfflineFeatureLayer(chosen.use_embedding) if variant == "feature_layer"
                         else chosen)
            result = _offline(generator, texts, check, variant)
        else:
            result = _ask(chosen, texts, key_prompt, check, settings.max_repairs, progress,
                          variant)
        if cache is not None and _report_ok(result.report):
            cache.put(key, result.structure.provider, model, _to_cache(result))
    return result


def _provider(provider: str | object | None, settings: LLMSettings) -> Any:
    if provider is None:
        provider = settings.provider
    if provider == "offline":
        return OfflineRestructurer()
    if provider == "openai":
        return OpenAIChatProvider(settings)
    if isinstance(provider, str):
        raise ValueError(f"unknown provider {provider!r}; use 'offline' or 'openai'")
    return provider


def _offline(restructurer: OfflineRestructurer | OfflineFeatureLayer, texts: list[str],
             check: Checker, variant: str = "structure") -> RestructureResult:
    started = time.time()
    structure = restructurer.restructure(texts)
    error = _verdict(structure, check, variant)
    report = error[1]
    audit = [{"attempt": 1, "provider": "offline", "instructions": texts,
              "seconds": round(time.time() - started, 3), "error": error[0]}]
    if error[0] is not None:
        raise RestructureFailed(
            f"The built-in restructurer produced a structure that failed its own check "
            f"({error[0]}); please report this with the instructions used.", 1, audit)
    return RestructureResult(structure=structure, report=report, attempts=1, audit=audit)


def _ask(chat: OpenAIChatProvider, texts: list[str], messages: list[dict[str, str]],
         check: Checker, max_repairs: int, progress: Progress | None,
         variant: str = "structure") -> RestructureResult:
    conversation = list(messages)
    audit: list[dict[str, Any]] = []
    problem = ""
    for attempt in range(1, max_repairs + 2):
        entry: dict[str, Any] = {"attempt": attempt, "provider": chat.name, "model": chat.model}
        audit.append(entry)
        try:
            reply = chat.chat(conversation, progress)
        except ProviderError as exc:
            entry["error"] = str(exc)
            entry["http"] = getattr(exc, "audit", [])
            raise RestructureFailed(_sentence(str(exc)), attempt, audit) from exc
        entry["http"] = reply.audit
        entry["reply"] = reply.text
        try:
            structure = parse_reply(reply.text)
        except PolicyError as exc:
            problem = str(exc)
        else:
            structure.provider, structure.model = chat.name, reply.model
            structure.instructions = list(texts)
            error, report = _verdict(structure, check, variant)
            if error is None:
                return RestructureResult(structure=structure, report=report, attempts=attempt,
                                         audit=audit)
            problem = error
        entry["error"] = problem
        conversation = [*conversation, {"role": "assistant", "content": reply.text},
                        {"role": "user", "content": render_repair(problem)}]
    raise RestructureFailed(
        f"The language model did not produce a usable policy after {max_repairs + 1} tries; "
        f"the last problem was: {_clause(problem)}", max_repairs + 1, audit)


def _verdict(structure: Structure, check: Checker, variant: str = "structure"
             ) -> tuple[str | None, Any]:
    """(None, report) when the structure passes validation and the checks, else (error, report)."""
    features = variant == "feature_layer"
    try:
        validate_code(structure.code, class_name=FEATURES_CLASS if features else POLICY_CLASS)
    except PolicyError as exc:
        return str(exc), None
    with _checking:
        report = check(structure.code)
    if not _report_ok(report):
        return str(getattr(report, "error", None) or "the structure failed its checks"), report
    if features:
        problem = feature_layer_problem(structure, report)
        if problem is not None:
            return problem, report
    return None, report


def _report_ok(report: Any) -> bool:
    return bool(getattr(report, "ok", False))


def _sentence(text: str) -> str:
    text = " ".join(text.split())
    return text if text.endswith((".", "!", "?")) else text + "."


def _clause(text: str) -> str:
    text = " ".join(text.split()).rstrip(".")
    return (text[:1].lower() + text[1:] if text[:2] != text[:2].upper() else text) + "."


def _report_dict(report: Any) -> dict[str, Any]:
    if hasattr(report, "to_dict"):
        return dict(report.to_dict())
    if is_dataclass(report) and not isinstance(report, type):
        return asdict(report)
    return {"ok": _report_ok(report)}


def _to_cache(result: RestructureResult) -> dict[str, Any]:
    return {"structure": result.structure.to_dict(), "report": _report_dict(result.report),
            "attempts": result.attempts}


def _from_cache(value: dict[str, Any] | None) -> RestructureResult | None:
    if not value or "structure" not in value:
        return None
    try:
        structure = Structure.from_dict(value["structure"])
        report = _report_from_dict(value.get("report") or {})
    except (TypeError, ValueError, KeyError):
        return None
    return RestructureResult(structure=structure, report=report, cached=True,
                             attempts=int(value.get("attempts", 1)), audit=[])


def _report_from_dict(data: dict[str, Any]) -> Any:
    from interpretrt.policy import checks

    cls = checks.StructureReport
    if hasattr(cls, "from_dict"):
        return cls.from_dict(data)
    fields = getattr(cls, "__dataclass_fields__", {})
    return cls(**{k: v for k, v in data.items() if k in fields})
