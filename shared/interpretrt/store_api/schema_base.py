"""The building blocks of the store's API models: the request and response bases and the text
types every field of free text uses. `schemas` and `protocol_schemas` both build on these."""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict

from interpretrt.input_rules import check_plain_text

#: Longest free-text field (descriptions, error sentences, progress messages), in characters.
MAX_TEXT_CHARS = 4000

#: Text on one line (names, labels, codes): no control characters at all.
Line = Annotated[str, AfterValidator(check_plain_text)]
#: Text that may span lines (descriptions, reasons, code): tab and newline allowed.
Prose = Annotated[str, AfterValidator(lambda text: check_plain_text(text, multiline=True))]


class Input(BaseModel):
    """Base of every request body: unknown fields are refused."""

    model_config = ConfigDict(extra="forbid")


class Output(BaseModel):
    """Base of every response body: unknown fields are ignored (forward compatibility)."""

    model_config = ConfigDict(extra="ignore", from_attributes=True)
