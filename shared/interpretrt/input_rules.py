"""The rules for text and JSON that arrive from outside, shared by every service that stores them.

PostgreSQL cannot store NUL in a text column, nor a lone UTF-16 surrogate anywhere (it has no
UTF-8 form), and a control character in a label or an instruction is never what a person meant:
`check_plain_text` refuses them with a sentence saying which character and where. Tab, newline
and carriage return are allowed in multi-line text (descriptions, reasons, code) only. A
service's own diagnostics (a job's error text) are made storable by `scrub_text` instead.

JSON values are bounded in depth: `loads_json` turns Python's RecursionError on a deeply nested
document (and its refusal of a 5000-digit number) into a `ValueError` with a message, and
`check_json_value` walks a parsed value without recursion. This module imports nothing but the
standard library: the store's image has no numpy or torch.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

#: Deepest nesting accepted in a JSON value from outside (metrics, payloads, messages).
MAX_JSON_DEPTH = 32
#: Characters refused in one-line text: every C0 control, and lone surrogates.
_SINGLE_LINE_BAD = re.compile("[\x00-\x1f\ud800-\udfff]")
#: Multi-line text may also hold tab, newline and carriage return.
_MULTILINE_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff]")
_SURROGATE = re.compile("[\ud800-\udfff]")


def plain_text_problem(text: str, *, multiline: bool = False) -> str | None:
    """What is wrong with `text` as plain text (None: nothing)."""
    found = (_MULTILINE_BAD if multiline else _SINGLE_LINE_BAD).search(text)
    if found is None:
        return None
    index, char = found.start(), found.group()
    if 0xD800 <= ord(char) <= 0xDFFF:
        return (f"holds a lone UTF-16 surrogate (U+{ord(char):04X}) at position {index}, which "
                "is not text: send valid Unicode")
    allowed = "tab and newline are allowed" if multiline else "send it on one line"
    name = "NUL" if char == "\0" else f"U+{ord(char):04X}"
    return (f"holds the control character {name} at position {index}: send plain text without "
            f"control characters ({allowed})")


def scrub_text(text: str) -> str:
    """`text` with every character `check_plain_text(multiline=True)` refuses replaced by
    U+FFFD: for diagnostics a service writes (a job's error, a progress message), which must be
    stored whatever an exception's text held, rather than refused."""
    return _MULTILINE_BAD.sub("\ufffd", text)


def check_plain_text(text: str, *, multiline: bool = False) -> str:
    """`text` unchanged, or `ValueError` saying which character is not allowed."""
    problem = plain_text_problem(text, multiline=multiline)
    if problem is not None:
        raise ValueError(f"the text {problem}")
    return text


def loads_json(text: str | bytes, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """`json.loads(text)`, refusing (`ValueError`) documents nested deeper than `max_depth`."""
    try:
        value = json.loads(text)
    except RecursionError:
        raise ValueError(f"the JSON nests too deeply; send at most {max_depth} levels") from None
    except json.JSONDecodeError:
        raise
    except ValueError:  # int() refuses numbers of more than 4300 digits
        raise ValueError("the JSON holds a number with thousands of digits; send ordinary "
                         "numbers") from None
    check_json_value(value, max_depth=max_depth)
    return value


def check_json_value(value: Any, *, max_depth: int = MAX_JSON_DEPTH,
                     plain_strings: bool = False) -> None:
    """Refuse (`ValueError`) a parsed JSON value nested deeper than `max_depth`, holding NaN or
    infinity, or holding a string that is not valid Unicode (or, with `plain_strings`, that
    holds control characters other than tab and newline)."""
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth > max_depth:
                raise ValueError(f"the JSON nests more than {max_depth} levels deep; send a "
                                 "flatter value")
            children = list(item.items()) if isinstance(item, dict) else list(enumerate(item))
            for key, child in children:
                if isinstance(key, str):
                    _check_json_string(key, plain_strings)
                stack.append((child, depth + 1))
        elif isinstance(item, str):
            _check_json_string(item, plain_strings)
        elif isinstance(item, float) and not math.isfinite(item):
            raise ValueError(f"the JSON holds NaN or infinity ({item!r}); send finite numbers")


def _check_json_string(text: str, plain: bool) -> None:
    problem = plain_text_problem(text, multiline=True) if plain else _surrogate_problem(text)
    if problem is not None:
        raise ValueError(f"a string in the JSON {problem}")


def _surrogate_problem(text: str) -> str | None:
    found = _SURROGATE.search(text)
    if found is None:
        return None
    return (f"holds a lone UTF-16 surrogate (U+{ord(found.group()):04X}) at position "
            f"{found.start()}, which is not text: send valid Unicode")


def short_repr(value: object, limit: int = 60) -> str:
    """`repr(value)` cut to `limit` characters, for error messages that quote what was sent (a
    huge integer is described by its size: Python refuses to print one of 4300+ digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
