"""The restructure pipeline: instructions in, a checked structure out.

`restructure(instructions, provider=None)` follows one path:

    cache? -> render the prompt -> ask the provider -> parse_reply -> validate_code
           -> check_structure (sandboxed dry run and probes) -> cache -> RestructureResult

With the `openai` provider a reply that fails any step is sent back with the problem appended as a
user turn, at most `max_repairs` times; then `RestructureFailed` carries one sentence an
experimenter can read. The `offline` provider is deterministic, so it is never re-asked.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import Any

from interpretrt.policy.errors import PolicyError
from interpretrt.policy.structure import Structure, parse_reply
from interpretrt.policy.validation import validate_code
from interpretrt.restructurer.cache import ResultCache, cache_key
from interpretrt.restructurer.errors import ProviderError, RestructureFailed
from interpretrt.restructurer.offline import OfflineRestructurer, library_version
from interpretrt.restructurer.openai_provider import OpenAIChatProvider, Progress
from interpretrt.restructurer.prompts import build_messages, render_repair
from interpretrt.restructurer.settings import LLMSettings

Checker = Callable[[str], Any]


@dataclass
class RestructureResult:
    """A checked structure and how it was obtained."""

    structure: Structure
    report: Any  # interpretrt.policy.checks.StructureReport
    cached: bool = False
    attempts: int = 1
    audit: list[dict[str, Any]] = field(default_factory=list)


def default_checker() -> Checker:
    """`interpretrt.policy.checks.check_structure` (validation, sandboxed dry run, probes)."""
    from interpretrt.policy.checks import check_structure

    return check_structure


def restructure(instructions: Sequence[str], provider: str | object | None = None, *,
                settings: LLMSettings | None = None, progress: Progress | None = None,
                checker: Checker | None = None, use_cache: bool | None = None
                ) -> RestructureResult:
    """Turn instructions into a checked structure; raise `RestructureFailed` if none is found.

    ``provider`` is ``"offline"``, ``"openai"``, a provider object, or None for the settings'
    choice (``offline`` by default).
    """
    settings = settings or LLMSettings()
    texts = [" ".join(t.split()) for t in instructions if t and t.strip()]
    chosen = _provider(provider, settings)
    check = checker or default_checker()
    cache = ResultCache(settings.cache_dir) if (
        settings.cache_enabled if use_cache is None else use_cache) else None
    if isinstance(chosen, OfflineRestructurer):
        key_prompt: Any = {"instructions": texts, "library": library_version()}
        model = chosen.model
    else:
        key_prompt = build_messages(texts, settings.prompts_dir)
        model = chosen.model
    key = cache_key(chosen.provider if isinstance(chosen, OfflineRestructurer) else chosen.name,
                    model, key_prompt)
    if cache is not None:
        hit = _from_cache(cache.get(key))
        if hit is not None:
            return hit
    if isinstance(chosen, OfflineRestructurer):
        result = _offline(chosen, texts, check)
    else:
        result = _ask(chosen, texts, key_prompt, check, settings.max_repairs, progress)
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


def _offline(restructurer: OfflineRestructurer, texts: list[str], check: Checker
             ) -> RestructureResult:
    started = time.time()
    structure = restructurer.restructure(texts)
    error = _verdict(structure, check)
    report = error[1]
    audit = [{"attempt": 1, "provider": "offline", "instructions": texts,
              "seconds": round(time.time() - started, 3), "error": error[0]}]
    if error[0] is not None:
        raise RestructureFailed(
            f"The built-in restructurer produced a structure that failed its own check "
            f"({error[0]}); please report this with the instructions used.", 1, audit)
    return RestructureResult(structure=structure, report=report, attempts=1, audit=audit)


def _ask(chat: OpenAIChatProvider, texts: list[str], messages: list[dict[str, str]],
         check: Checker, max_repairs: int, progress: Progress | None) -> RestructureResult:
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
            error, report = _verdict(structure, check)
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


def _verdict(structure: Structure, check: Checker) -> tuple[str | None, Any]:
    """(None, report) when the structure passes validation and the checks, else (error, report)."""
    try:
        validate_code(structure.code)
    except PolicyError as exc:
        return str(exc), None
    report = check(structure.code)
    if not _report_ok(report):
        return str(getattr(report, "error", None) or "the structure failed its checks"), report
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
