"""A policy structure (the four sections of an LLM reply) and the parser that reads one.

The reply format is `[Variables]`, `[Structure Description]`, `[Connections]`, `[Code]`. Real
replies wander: sections come reordered or missing, headings get markdown decoration
(`**[Code]**`, `### [Code]`, `## Code:`), code sits in fences with or without a language, and
prose surrounds everything. `parse_reply` accepts all of that; only a reply with no code at all is
an error. This module never runs or checks the code (that is `validation` and `sandbox`).
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from typing import Any

from interpretrt.policy.errors import StructureParseError

# Canonical section keys and the heading texts that mean them (lower-case, spaces collapsed).
SECTION_TITLES: dict[str, str] = {
    "variables": "Variables",
    "description": "Structure Description",
    "connections": "Connections",
    "code": "Code",
}
_HEADING_ALIASES: dict[str, str] = {
    "variables": "variables",
    "variable": "variables",
    "variables extraction": "variables",
    "variable extraction": "variables",
    "structure description": "description",
    "description": "description",
    "structure": "description",
    "connections": "connections",
    "connection": "connections",
    "plan the connections": "connections",
    "plan connections": "connections",
    "connection plan": "connections",
    "code": "code",
    "implementation": "code",
    "pytorch code": "code",
    "final implementation": "code",
}
# A bracketed heading, with or without decoration; text may follow on the same line.
_BRACKETED = re.compile(
    r"^\s*(?:#{1,6}\s*)?[*_`]*\s*\[\s*(?P<name>[A-Za-z ]+?)\s*\]"
    r"\s*[*_`]*\s*:?\s*[*_`]*(?P<rest>.*)$"
)
# A bare heading needs real markdown decoration (### Code, **Code**, **Code:**) to count.
_BARE = re.compile(
    r"^\s*(?:#{1,6}\s+[*_]*|[*_]{2})\s*(?P<name>[A-Za-z ]+?)\s*:?\s*[*_]*\s*:?\s*$"
)
_FENCE = re.compile(r"^\s*(?P<fence>`{3,}|~{3,})\s*(?P<lang>[\w+.-]*)\s*$")


@dataclass
class Structure:
    """One policy structure: the four sections plus where it came from."""

    variables: str = ""
    description: str = ""
    connections: str = ""
    code: str = ""
    provider: str = ""
    model: str = ""
    instructions: list[str] = field(default_factory=list)
    unmapped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def sections(self) -> dict[str, str]:
        """The four sections by key (`variables`, `description`, `connections`, `code`)."""
        return {key: getattr(self, key) for key in SECTION_TITLES}

    def to_reply(self) -> str:
        """Render the four sections back in the reply format (the code in a ```py fence)."""
        parts = []
        for key, title in SECTION_TITLES.items():
            text = getattr(self, key).strip("\n")
            if key == "code":
                text = f"```py\n{text}\n```"
            parts.append(f"[{title}]\n{text}\n")
        return "\n".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Structure:
        known = {name: data[name] for name in cls.__dataclass_fields__ if name in data}
        return cls(**known)


def _heading(line: str) -> tuple[str, str] | None:
    """(section key, text after the heading) when the line is a section heading."""
    match = _BRACKETED.match(line) or _BARE.match(line)
    if match is None:
        return None
    name = " ".join(match.group("name").lower().split())
    key = _HEADING_ALIASES.get(name)
    if key is None:
        return None
    rest = match.groupdict().get("rest") or ""
    return key, rest.strip()


def _split_sections(text: str) -> tuple[dict[str, list[str]], list[str]]:
    """Lines per section key (later duplicates append), and the lines before any heading."""
    sections: dict[str, list[str]] = {}
    preamble: list[str] = []
    current: list[str] = preamble
    fence: str | None = None
    for line in text.splitlines():
        fence_match = _FENCE.match(line)
        if fence is None:
            found = _heading(line)
            if found is not None:
                key, rest = found
                current = sections.setdefault(key, [])
                if rest:
                    current.append(rest)
                continue
            if fence_match:
                fence = fence_match.group("fence")
        elif fence_match and fence_match.group("fence").startswith(fence[0] * 3) and (
            not fence_match.group("lang")
        ):
            fence = None
        current.append(line)
    return sections, preamble


def _fenced_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced block; an unterminated fence runs to the end."""
    blocks: list[tuple[str, str]] = []
    fence: str | None = None
    lang = ""
    body: list[str] = []
    for line in text.splitlines():
        match = _FENCE.match(line)
        if fence is None:
            if match:
                fence, lang, body = match.group("fence"), match.group("lang").lower(), []
        elif match and match.group("fence")[0] == fence[0] and not match.group("lang"):
            blocks.append((lang, "\n".join(body)))
            fence = None
        else:
            body.append(line)
    if fence is not None:
        blocks.append((lang, "\n".join(body)))
    return blocks


def _best_code_block(blocks: list[tuple[str, str]]) -> str | None:
    """The block most likely to be the model: one defining a class, else a python one."""
    python = [body for lang, body in blocks if lang in ("", "py", "python", "python3", "pytorch")]
    for candidates in (
        [body for body in python if "class RacecarPolicy" in body],
        [body for body in python if re.search(r"^\s*class\s+\w+", body, re.M)],
        [body for body in python if body.strip()],
    ):
        if candidates:
            return max(candidates, key=len)
    return None


def _section_code(lines: list[str]) -> str:
    """The code of a `[Code]` section: its best fenced block, else the section's own text."""
    text = "\n".join(lines)
    block = _best_code_block(_fenced_blocks(text))
    if block is not None:
        return block.strip("\n")
    return text.strip("\n")


def parse_reply(text: str) -> Structure:
    """Read an LLM reply (or a bare code file) into a `Structure`.

    Raises `StructureParseError` when there is no `[Code]` section and no fenced code anywhere.
    """
    if not text or not text.strip():
        raise StructureParseError(
            "The reply is empty; send the four sections [Variables], [Structure Description], "
            "[Connections] and [Code]."
        )
    sections, _preamble = _split_sections(text)
    if not sections:
        # Some replies wrap everything in one ```markdown fence: read inside it.
        for _lang, body in _fenced_blocks(text):
            if any(_heading(line) for line in body.splitlines()):
                sections, _preamble = _split_sections(body)
                break
    structure = Structure()
    for key in ("variables", "description", "connections"):
        if key in sections:
            setattr(structure, key, "\n".join(sections[key]).strip("\n").strip())
        else:
            structure.notes.append(
                f"The reply had no [{SECTION_TITLES[key]}] section; it is left empty."
            )
    code = _section_code(sections["code"]) if "code" in sections else ""
    if not code.strip():
        block = _best_code_block(_fenced_blocks(text))
        if block is None or not block.strip():
            raise StructureParseError(
                "The reply has no [Code] section and no code block; send the model's code under "
                "a [Code] heading, e.g. in a ```py fence."
            )
        code = block.strip("\n")
        structure.notes.append("The reply had no [Code] section; the code block was used.")
    structure.code = code + "\n"
    return structure


def parse_source(text: str) -> Structure:
    """Read either a bare `.py` source or a whole reply: bare code becomes the `[Code]` section."""
    if _looks_like_bare_code(text):
        return Structure(
            code=text.strip("\n") + "\n",
            notes=["The file held only code; the other three sections are empty."],
        )
    return parse_reply(text)


def _looks_like_bare_code(text: str) -> bool:
    from interpretrt.policy import parsing

    if any(_heading(line) for line in text.splitlines()):
        return False
    try:
        parsing.parse(text)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return False
    return True
