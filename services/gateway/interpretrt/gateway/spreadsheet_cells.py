"""CSV cells that a spreadsheet opens as data, never as a formula.

A cell whose text starts with `=`, `+`, `-`, `@`, tab or carriage return is read as a formula by
Excel, LibreOffice and Google Sheets, so a participant's label or instruction such as
`=HYPERLINK(...)` would run when the experimenter opens the export. Such a cell gets a leading
single quote (OWASP's rule for CSV injection); the quote shows, the formula does not run. Numbers
stay numbers: an int or float is written as is, and so is text that is exactly a number such as
`-3.5` (a spreadsheet reads it as the number it is, not as a formula).
"""

from __future__ import annotations

import json
import re
from datetime import datetime
from typing import Any

_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_PLAIN_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")


def neutralised(text: str) -> str:
    """`text`, with a leading quote when a spreadsheet would take it for a formula."""
    if text.startswith(_FORMULA_START) and not _PLAIN_NUMBER.fullmatch(text):
        return "'" + text
    return text


def cell(value: Any) -> Any:
    """One CSV cell: JSON for objects and lists, ISO 8601 for times, empty for None."""
    if isinstance(value, dict | list):
        return neutralised(json.dumps(value, sort_keys=True, separators=(",", ":")))
    if isinstance(value, datetime):
        return value.isoformat()
    if isinstance(value, str):
        return neutralised(value)
    return "" if value is None else value
