"""The strategy summary: the structure's description with its learned constants, and sign flips.

* Placeholders `{{name}}` / `{{name|raw}}` (two decimals) and `{{name|speed}}` (value x 100,
  rounded: speeds are stored as speed / 100) in the description are filled with the learned value
  of parameter `self.name`. A description without placeholders gets a short "Learned constants"
  list appended instead.
* A speed target above 100 reads "full speed": the speed reading stops at 100 (observations are
  clipped), so such a target only says "full throttle".
* A weight that training shrank to (almost) nothing is named with the sentence it belongs to:
  the demonstrations switched that part of the strategy off, and the person should know that an
  instruction is no longer acted on.
* `[Connections]` states the structure's intent: "w_x initialized positive", "depends on
  mean_x (positively correlated)" together with "w_x * mean_x". A weight whose learned sign
  contradicts its intent is reported in plain words (the paper saw a damping weight flip positive
  and the car wobble). A weight with no stated intent is compared with the sign it started from.
* A weight the code reads only through a sign-free form (``torch.abs``, ``softplus``, ``exp``, a
  square: `interpretrt.policy.param_forms`) is shown, checked for fading and quoted with the value
  the structure computes with (softplus(-3.2) = 0.04), and never reported as flipped: its stored
  sign does nothing. The forms come from the code when the caller has it, else from how
  `[Connections]` writes the name (``softplus(w_damp)``, ``|w_damp|``).

Pure text work on numbers: no torch, nothing is run.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from interpretrt.policy.param_forms import (
    effective_value,
    forms_from_text,
    is_sign_free,
    parameter_forms,
)

_PLACEHOLDER = re.compile(r"\{\{\s*([A-Za-z_]\w*)\s*(?:\|\s*([A-Za-z_]\w*)\s*)?\}\}")
_SIGN_WORD = re.compile(r"\b(positiv\w*|negativ\w*)", re.I)
_CORRELATED = re.compile(r"([A-Za-z_]\w*)\s*\(\s*(positively|negatively)\s+correlated", re.I)
SIGN_TOLERANCE = 1e-3
SPEED_HINTS = ("speed", "velocity", "v_")
#: A weight is "faded" when training left less than this share of its starting size...
FADED_SHARE = 0.1
#: ... and it started at least this big (smaller starts are too small to call switched off).
FADED_MIN_START = 0.02
#: The sentence of a description holding the placeholder of parameter %s (a regex template).
_SENTENCE_OF = r"[^.!?]*\{\{\s*%s\s*(?:\|[^}]*)?\}\}[^.!?]*[.!?]?"


@dataclass
class SignFlip:
    """A parameter whose learned sign contradicts what the structure meant it to be."""

    name: str
    intended: int
    learned: float
    source: str
    message: str


@dataclass
class StrategySummary:
    """The filled-in description and what a person should know about the learned weights."""

    text: str
    constants: dict[str, float | list[Any]]
    sign_flips: list[SignFlip] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _scalar(value: Any) -> float | None:
    while isinstance(value, list) and len(value) == 1:
        value = value[0]
    if isinstance(value, int | float):
        return float(value)
    return None


def _render(value: Any, how: str) -> str:
    number = _scalar(value)
    if number is None:
        flat = _flatten(value)
        return "[" + ", ".join(_render(item, how) for item in flat[:8]) + (
            ", ..." if len(flat) > 8 else "") + "]"
    if how == "speed":
        if number > 1.0:
            return f"full speed (target {round(number * 100):d}; the speed reading stops at 100)"
        return f"{round(number * 100):d}"
    return f"{0.0 if abs(number) < 0.005 else number:.2f}"  # never "-0.00"


def _flatten(value: Any) -> list[float]:
    if isinstance(value, list):
        return [item for sub in value for item in _flatten(sub)]
    return [float(value)]


def fill_placeholders(description: str, params: dict[str, Any]) -> tuple[str, list[str], int]:
    """(text, notes, number of placeholders) with every `{{name|filter}}` replaced."""
    notes: list[str] = []
    count = 0

    def replace(match: re.Match[str]) -> str:
        nonlocal count
        count += 1
        name, how = match.group(1), (match.group(2) or "raw").lower()
        if name not in params:
            notes.append(f"The summary names `{name}`, which is not a parameter of the structure.")
            return f"{name}(?)"
        if how not in ("raw", "speed"):
            notes.append(f"The summary asks for `{name}|{how}`; only `raw` and `speed` exist, so "
                         "it shows the raw value.")
            how = "raw"
        return _render(params[name], how)

    return _PLACEHOLDER.sub(replace, description), notes, count


def _constants_list(params: dict[str, Any]) -> str:
    lines = ["Learned constants:"]
    for name, value in params.items():
        line = f"  - {name} = {_render(value, 'raw')}"
        number = _scalar(value)
        if number is not None and any(hint in name.lower() for hint in SPEED_HINTS):
            line += f" (speed {round(number * 100)})"
        lines.append(line)
    return "\n".join(lines)


def intended_signs(connections: str, names: list[str]) -> dict[str, tuple[int, str]]:
    """Parameter name -> (+1 or -1, the phrase that says so), from the `[Connections]` text."""
    intents: dict[str, tuple[int, str]] = {}
    if not connections:
        return intents
    # 1. A clause that names exactly one parameter and a sign: "w_x initialized positive (0.3)".
    for clause in re.split(r"[,;\n]", connections):
        present = [n for n in names if re.search(rf"\b{re.escape(n)}\b", clause)]
        signs = _SIGN_WORD.findall(clause)
        if len(present) == 1 and len(signs) == 1:
            intents.setdefault(present[0], (_sign_of(signs[0]), clause.strip(" -*")))
    # 2. A feature's stated correlation, carried by the weight that multiplies it.
    for block in re.split(r"\n\s*[*•]\s", "\n" + connections):
        for feature, word in _CORRELATED.findall(block):
            for name in names:
                if name in intents:
                    continue
                product = (rf"\b{re.escape(name)}\s*\*\s*\(?\s*{re.escape(feature)}\b|"
                           rf"\b{re.escape(feature)}\s*\)?\s*\*\s*{re.escape(name)}\b")
                if re.search(product, block):
                    intents[name] = (_sign_of(word),
                                     f"depends on {feature} ({word.lower()} correlated)")
    return intents


def _sign_of(word: str) -> int:
    return 1 if word.lower().startswith("positiv") else -1


def _sign_word(sign: int) -> str:
    return "positive" if sign > 0 else "negative"


def find_sign_flips(learned: dict[str, Any], connections: str = "",
                    initial: dict[str, Any] | None = None,
                    sign_free: frozenset[str] = frozenset()) -> list[SignFlip]:
    """Scalar parameters whose learned sign contradicts [Connections] (else their start).

    Names in `sign_free` (read only through abs, softplus, exp, ...) are never flipped.
    """
    scalars = {name: _scalar(value) for name, value in learned.items()}
    names = [name for name, value in scalars.items()
             if value is not None and name not in sign_free]
    intents = intended_signs(connections, names)
    flips: list[SignFlip] = []
    for name in names:
        value = scalars[name]
        assert value is not None
        if name in intents:
            sign, phrase = intents[name]
            source = f"[Connections]: “{phrase}”"
        else:
            start = _scalar((initial or {}).get(name))
            if start is None or abs(start) < SIGN_TOLERANCE:
                continue
            sign, source = (1 if start > 0 else -1), f"it started at {start:+.2f}"
        if value * sign < 0 and abs(value) > SIGN_TOLERANCE:
            flips.append(SignFlip(
                name=name, intended=sign, learned=value, source=source,
                message=(
                    f"`{name}` was meant to be {_sign_word(sign)} ({source}), but the "
                    f"demonstrations turned it {_sign_word(-sign)} ({value:+.2f}): that part of "
                    "the strategy now pushes the other way than intended, which can make the car "
                    "wobble or drift. Check the demonstrations, or say in an instruction which "
                    "way it should go."
                ),
            ))
    return flips


def find_faded(learned: dict[str, Any], initial: dict[str, Any] | None,
               description: str = "", skip: frozenset[str] = frozenset()) -> list[str]:
    """Messages for scalar weights (but those in `skip`) that training shrank to almost nothing."""
    messages = []
    for name, value in learned.items():
        if name in skip:
            continue
        after, before = _scalar(value), _scalar((initial or {}).get(name))
        if after is None or before is None or abs(before) < FADED_MIN_START:
            continue
        if abs(after) >= FADED_SHARE * abs(before):
            continue
        match = re.search(_SENTENCE_OF % re.escape(name), description or "")
        quoted = (f": “{fill_placeholders(match.group(0).strip(), learned)[0]}”"
                  if match else ".")
        messages.append(
            f"`{name}` shrank from {_render(before, 'raw')} to {_render(after, 'raw')} in "
            f"training, so the demonstrations switched off this part of the strategy{quoted} If "
            "you want it, show it in a demonstration or say it again in an instruction."
        )
    return messages


def sign_forms(params: dict[str, Any], connections: str = "",
               code: str | None = None) -> dict[str, str]:
    """Parameter name -> form ('signed', 'softplus', ...): from the code if given, else the text."""
    if code:
        forms = parameter_forms(code)
        return {name: forms.get(name, "signed") for name in params}
    text_forms = forms_from_text(connections, params)
    return {name: text_forms.get(name, "signed") for name in params}


def effective_params(params: dict[str, Any] | None, forms: dict[str, str]) -> dict[str, Any]:
    """The values the structure computes with: scalars of a sign-free form transformed."""
    out: dict[str, Any] = {}
    for name, value in (params or {}).items():
        number = _scalar(value)
        form = forms.get(name, "signed")
        out[name] = (effective_value(form, number)
                     if number is not None and is_sign_free(form) else value)
    return out


def summarize(description: str, learned_params: dict[str, Any], connections: str = "",
              initial_params: dict[str, Any] | None = None,
              code: str | None = None) -> StrategySummary:
    """Fill the description with the learned constants and report sign flips.

    `code`, when given, says how each parameter is used (see `sign_forms`).
    """
    forms = sign_forms({**(initial_params or {}), **learned_params}, connections, code)
    sign_free = frozenset(name for name, form in forms.items() if is_sign_free(form))
    learned_params = effective_params(learned_params, forms)
    initial_params = effective_params(initial_params, forms) if initial_params else None
    text, notes, count = fill_placeholders(description or "", learned_params)
    if count == 0 and learned_params:
        text = (text.rstrip() + "\n\n" if text.strip() else "") + _constants_list(learned_params)
    constants: dict[str, float | list[Any]] = {}
    for name, value in learned_params.items():
        scalar = _scalar(value)
        constants[name] = value if scalar is None else scalar
    flips = find_sign_flips(learned_params, connections, initial_params, sign_free)
    # a flipped weight already has its message; the quoted sentence sees every value
    faded = find_faded(learned_params, initial_params, description,
                       skip=frozenset(flip.name for flip in flips))
    return StrategySummary(text=text, constants=constants, sign_flips=flips,
                           notes=notes + faded)


def summarize_artifact(artifact: Any) -> StrategySummary:
    """The summary of a loaded `PolicyArtifact` (its sections and learned parameters)."""
    if artifact.kind == "mlp":
        return StrategySummary(
            text="This agent is a plain neural network (an MLP): it has no readable strategy, "
                 "only 5,000 or so weights fitted to the demonstrations.",
            constants={},
        )
    sections = artifact.sections or {}
    learned, initial = artifact.learned_params, artifact.initial_params
    if artifact.kind == "feature_mlp":
        # The description speaks of the feature layer's constants, not the MLP's weights.
        learned, initial = _feature_layer_params(learned), _feature_layer_params(initial)
    return summarize(sections.get("description", ""), learned,
                     sections.get("connections", ""), initial,
                     code=getattr(artifact, "code", None))


def _feature_layer_params(params: dict[str, Any] | None) -> dict[str, Any]:
    return {name.removeprefix("features."): value for name, value in (params or {}).items()
            if name.startswith("features.")}
