"""Every part's settings class, and the table of their environment variables.

`docs/configuration.md` lists what `render_markdown()` produces (`interpret settings` prints it),
so the page is read off the classes rather than typed twice; a test checks that every variable of
every class below appears on the page. A part whose package is not installed is left out.
"""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from pydantic import AliasChoices, SecretStr
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings

#: (part, module, class), in the order the page lists them.
PARTS: tuple[tuple[str, str, str], ...] = (
    ("Store (service)", "interpretrt.store.settings", "StoreSettings"),
    ("Store clients (workers, simulator, gateway)", "interpretrt.store_api.client",
     "StoreClientSettings"),
    ("Gateway", "interpretrt.gateway.settings", "GatewaySettings"),
    ("Simulator", "interpretrt.simulator.settings", "SimulatorSettings"),
    ("Restructurer (LLM provider)", "interpretrt.restructurer.settings", "LLMSettings"),
    ("Sandbox (structure code)", "interpretrt.policy.sandbox", "SandboxLimits"),
    ("Job system (dispatch, workers, reconciler)", "interpretrt.jobs.settings", "JobsSettings"),
    ("Flower (the queue monitor, `python -m interpretrt.jobs.flower`)", "interpretrt.jobs.flower",
     "FlowerSettings"),
    ("Launcher (`interpret up`)", "interpretrt.launcher.settings", "LauncherSettings"),
)


@dataclass(frozen=True)
class Setting:
    """One environment variable of one part."""

    names: tuple[str, ...]
    default: str
    meaning: str


def _field_comments(cls: type) -> dict[str, str]:
    """Each field's sentence, as the classes document them: the `#:` comment lines above it, or
    a one-line string right below it (an attribute docstring)."""
    comments: dict[str, str] = {}
    pending: list[str] = []
    previous = ""  # the field on the line before, if any
    docstring: list[str] | None = None  # the lines of a field's docstring being read
    for line in inspect.getsource(cls).splitlines():
        text = line.strip()
        if docstring is not None:
            docstring.append(text.removesuffix('"""'))
            if text.endswith('"""'):
                comments[previous] = " ".join(part for part in docstring if part)
                docstring, previous = None, ""
            continue
        if text.startswith("#:"):
            pending.append(text[2:].strip())
            previous = ""
            continue
        if previous and text.startswith('"""') and previous not in comments:
            if len(text) > 6 and text.endswith('"""'):
                comments[previous] = text[3:-3].strip()
            else:
                docstring = [text[3:]]
                continue
        name = text.split(":", 1)[0].strip()
        is_field = name.isidentifier() and ":" in text and not text.startswith(("def ", "class "))
        if pending and is_field:
            comments[name] = " ".join(pending)
        pending = []
        previous = name if is_field else ""
    return comments


def _names(prefix: str, name: str, field: FieldInfo) -> tuple[str, ...]:
    alias = field.validation_alias
    if isinstance(alias, AliasChoices):
        return tuple(choice for choice in alias.choices
                     if isinstance(choice, str) and choice.isupper())
    if isinstance(alias, str):
        return (alias.upper(),)
    return ((prefix + name).upper(),)


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "(required)"
    value: Any = field.default
    if isinstance(value, SecretStr):  # the development defaults are public: say what they are
        value = value.get_secret_value()
    if value is None:
        return "(unset)"
    if isinstance(value, str) and not value:
        return '""'
    return f"`{value}`"


def settings_of(cls: type[BaseSettings]) -> list[Setting]:
    prefix = str(cls.model_config.get("env_prefix", ""))
    comments = _field_comments(cls)
    return [Setting(_names(prefix, name, field), _default(field),
                    field.description or comments.get(name, ""))
            for name, field in cls.model_fields.items()]


def installed_parts() -> list[tuple[str, str, type[BaseSettings]]]:
    """(part, import path, class) for every part present in this checkout."""
    found = []
    for part, module_name, class_name in PARTS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError:
            continue
        found.append((part, f"{module_name}.{class_name}", getattr(module, class_name)))
    return found


def all_variable_names() -> set[str]:
    return {name for _, _, cls in installed_parts() for setting in settings_of(cls)
            for name in setting.names}


def render_markdown() -> str:
    """One section per part: its class and a table of variable, default, meaning."""
    lines: list[str] = []
    for part, path, cls in installed_parts():
        lines += [f"### {part}", "", f"`{path}`", "", "| variable | default | meaning |",
                  "|---|---|---|"]
        for setting in settings_of(cls):
            names = " or ".join(f"`{name}`" for name in setting.names)
            meaning = setting.meaning.replace("|", "\\|")
            lines.append(f"| {names} | {setting.default} | {meaning} |")
        lines.append("")
    return "\n".join(lines)
