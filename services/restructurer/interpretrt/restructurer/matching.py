"""Matching one instruction to the driving concepts of the offline library.

Three layers, in order:

1. the text is normalised (lower case, punctuation spaced out) and words that are one typo away
   from a keyword of the library are corrected;
2. keyword rules (`Concept.patterns`) decide; numbers are read exactly ("Desired speed is 70." is
   a target of 0.70; "never faster than 50" a cap of 0.50);
3. only when no rule fires, the sentence-embedding model compares the instruction with each
   concept's example phrasings; below `EMBEDDING_THRESHOLD` the instruction is left unmapped.

The result says which layer decided, so a person can see why an instruction mapped as it did.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from interpretrt.restructurer.concepts import CONCEPTS, CONCEPTS_BY_KEY

#: Cosine similarity an instruction needs with a concept's example to map by embedding.
EMBEDDING_THRESHOLD = 0.45
#: Other concepts within this margin of the best embedding match are taken too.
EMBEDDING_MARGIN = 0.02

_NUMBER = re.compile(r"(?<![\w.])(\d{1,3}(?:\.\d+)?)(?!\s*(?:tiles?|seconds?|secs?|s\b|m\b|"
                     r"meters?|metres?|%|degrees?|deg\b|times?|laps?))")
_SPEED_CONTEXT = re.compile(r"\b(speed|fast|faster|slow|slower|slowly|go|drive|driving|pace|"
                            r"velocity|km|kmh|kph|mph|accelerate|cruise|limit|exceed|above|"
                            r"below|under|over|max|maximum|min|minimum)\b")
_CAP_CUE = re.compile(r"\b(never|exceed|exceeding|max|maximum|top speed|limit|cap|capped|at most|"
                      r"no more than|not more than|under|below|faster than|above|over)\b")
_CORNER_CUE = re.compile(r"\b(corner|corners|turn|turns|turning|bend|bends|curve|curves|sharp|"
                         r"hairpin)\b")
_STRAIGHT_CUE = re.compile(r"\b(straight|straights|straightaway)\b")
_CLAUSE_SPLIT = re.compile(r"[,;.!?]|\b(?:and|but|then|otherwise|while)\b")
_WORD = re.compile(r"[a-z]+")
_COMMON_WORDS = (
    "the a an and or but to of in on at for with from by as is are be it its this that when "
    "if then than you your car drive driving road track speed fast slow turn turns corner "
    "corners always never keep stay go get try make sure let possible can should would "
    "dont doesnt cant wont isnt didnt please want need must")
_COMMON = frozenset(_COMMON_WORDS.split())


@dataclass
class Match:
    """How one instruction maps: concept keys (ordered), exact numbers, and which layer decided."""

    instruction: str
    concepts: list[str] = field(default_factory=list)
    numbers: dict[str, float] = field(default_factory=dict)
    method: str = "none"  # "rule", "embedding" or "none"
    score: float | None = None
    normalised: str = ""

    @property
    def mapped(self) -> bool:
        return bool(self.concepts)


@lru_cache(maxsize=1)
def _vocabulary() -> frozenset[str]:
    """Every literal word in the library's patterns and examples, plus common words."""
    words: set[str] = set(_COMMON)
    for concept in CONCEPTS:
        for text in (*concept.patterns, *concept.examples, concept.title):
            words.update(w for w in _WORD.findall(text.replace("\\b", " ").replace("\\w", " "))
                         if len(w) >= 3)
    return frozenset(words)


#: Words people write for a keyword that sounds the same; real words, so never "corrected".
HOMOPHONES = {"break": "brake", "breaks": "brakes", "breaking": "braking", "brakeing": "braking",
              "coarse": "course"}
#: "faster then 50": "then" after a comparison means "than".
_THEN = re.compile(r"\b(\w+er|more|less|rather) then\b")


def normalise(text: str) -> str:
    """Lower case, single spaces, typos fixed against the library's vocabulary."""
    lowered = text.lower().replace("’", "'").replace("centre", "center")
    lowered = re.sub(r"([,;.!?()])", r" \1 ", lowered)
    vocabulary = _vocabulary()
    words = [_correct(word, vocabulary) for word in lowered.split()]
    return _THEN.sub(r"\1 than", " ".join(words))


def max_edits(word: str) -> int:
    """How many typing slips a word of this length may hold and still be recognised."""
    return 1 if len(word) < 8 else 2


def edit_distance(a: str, b: str, limit: int) -> int:
    """Optimal-string-alignment distance (a swap of two neighbours is one edit), or `limit + 1`
    as soon as it is certain to exceed `limit`."""
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    before: list[int] | None = None
    previous = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        row = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            row[j] = min(previous[j] + 1, row[j - 1] + 1, previous[j - 1] + (ca != cb))
            if before is not None and i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                row[j] = min(row[j], before[j - 2] + 1)
        if min(row) > limit:
            return limit + 1
        before, previous = previous, row
    return previous[-1]


def _correct(word: str, vocabulary: frozenset[str]) -> str:
    """The library word a typo stands for, or the word unchanged.

    Only a word that is neither a library word nor an English word is corrected ("show" and
    "master" are real words and stay; "slwo" and "fsat" are typos): that keeps sentences that are
    not instructions from turning into one. The nearest library word within `max_edits` wins;
    a tie goes to two swapped letters ("donw" is "down", not "don"), then to the more alike.
    A run-together pair ("slowdown") is split when both halves are library words.
    """
    if word in HOMOPHONES:
        return HOMOPHONES[word]
    if len(word) < 4 or word in vocabulary or not word.isalpha() or word in _english():
        return word
    limit = max_edits(word)
    best: tuple[tuple[int, bool, float], str] | None = None
    for candidate in vocabulary:
        distance = edit_distance(word, candidate, limit)
        if distance > limit:
            continue
        rank = (distance, not _swapped(word, candidate),
                -difflib.SequenceMatcher(None, word, candidate).ratio())
        if best is None or rank < best[0]:
            best = (rank, candidate)
    if best is not None:
        return best[1]
    for cut in range(3, len(word) - 1):
        head, tail = word[:cut], word[cut:]
        if head in vocabulary and tail in vocabulary:
            return f"{head} {tail}"
    return word


def _swapped(a: str, b: str) -> bool:
    """Whether `a` is `b` with two neighbouring letters swapped."""
    if len(a) != len(b):
        return False
    differ = [i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y]
    return (len(differ) == 2 and differ[1] == differ[0] + 1
            and a[differ[0]] == b[differ[1]] and a[differ[1]] == b[differ[0]])


@lru_cache(maxsize=1)
def _english() -> frozenset[str]:
    from interpretrt.restructurer import embedding

    return embedding.english_words()


def rule_concepts(normalised: str) -> list[str]:
    """Concept keys whose keyword rules fire, in library order."""
    # The rules were written with British and American spellings alike; match both forms.
    variants = (normalised, normalised.replace("center", "centre"))
    return [c.key for c in CONCEPTS
            if any(re.search(p, v) for p in c.patterns for v in variants)]


def read_numbers(normalised: str) -> dict[str, float]:
    """Speeds stated in the instruction, by the parameter they set (speed/100 scale).

    Each number is read in its own clause: a corner word makes it the corner speed, a straight
    word the straight speed, a limit word ("never", "max", "under") the cap, anything else the
    target speed. Numbers of tiles, seconds, percent... are not speeds and are skipped.
    """
    if not _SPEED_CONTEXT.search(normalised):
        return {}
    numbers: dict[str, float] = {}
    for clause in _CLAUSE_SPLIT.split(normalised):
        if not clause:
            continue
        for match in _NUMBER.finditer(clause):
            value = float(match.group(1))
            scaled = value / 100.0 if value > 1.0 else value
            scaled = min(max(scaled, 0.0), 1.0)
            if _CAP_CUE.search(clause):
                name = "v_cap"
            elif _CORNER_CUE.search(clause):
                name = "v_corner"
            elif _STRAIGHT_CUE.search(clause):
                name = "v_straight"
            else:
                name = "v_target"
            numbers.setdefault(name, round(scaled, 4))
    return numbers


_NUMBER_CONCEPT = {"v_cap": "speed_cap", "v_corner": "corner_speed",
                   "v_straight": "corner_speed", "v_target": "target_speed"}


def match_rules(instruction: str) -> Match:
    """The keyword-and-number layers only (no model): `method` is "rule" or "none"."""
    normalised = normalise(instruction)
    match = Match(instruction=instruction, normalised=normalised)
    concepts = rule_concepts(normalised)
    match.numbers = read_numbers(normalised)
    for name in match.numbers:
        concept = _NUMBER_CONCEPT[name]
        if concept not in concepts:
            concepts.append(concept)
    # A stated number settles what kind of speed it is: "keep the speed under 60" is a cap and
    # not also a target, "desired speed is 70" a target and not a cap.
    if "v_cap" in match.numbers and "v_target" not in match.numbers and (
            "target_speed" in concepts):
        concepts.remove("target_speed")
    if "speed_cap" in concepts and "go_fast" in concepts:
        concepts.remove("go_fast")  # "never go faster than 50" limits speed, it does not ask for it
    if match.numbers and "v_cap" not in match.numbers and "speed_cap" in concepts:
        concepts.remove("speed_cap")
    match.concepts = [c.key for c in CONCEPTS if c.key in concepts]
    if match.concepts:
        match.method = "rule"
    return match


@lru_cache(maxsize=1)
def _example_matrix() -> tuple[np.ndarray, tuple[str, ...]]:
    from interpretrt.restructurer import embedding

    keys: list[str] = []
    texts: list[str] = []
    for concept in CONCEPTS:
        for example in (concept.title, *concept.examples):
            keys.append(concept.key)
            texts.append(example)
    return embedding.embed(texts), tuple(keys)


def match_embedding(matches: Sequence[Match]) -> None:
    """Fill in the unmapped matches from the sentence-embedding model (one batch call)."""
    pending = [m for m in matches if not m.mapped]
    if not pending:
        return
    from interpretrt.restructurer import embedding

    examples, keys = _example_matrix()
    vectors = embedding.embed([m.instruction for m in pending])
    scores = vectors @ examples.T
    for match, row in zip(pending, scores, strict=True):
        best: dict[str, float] = {}
        for key, score in zip(keys, row, strict=True):
            best[key] = max(best.get(key, -1.0), float(score))
        top = max(best.values())
        match.score = round(top, 3)
        if top < EMBEDDING_THRESHOLD:
            continue
        chosen = {k for k, s in best.items() if s >= top - EMBEDDING_MARGIN}
        match.concepts = [c.key for c in CONCEPTS if c.key in chosen]
        match.method = "embedding"


def match_instructions(instructions: Sequence[str], use_embedding: bool = True) -> list[Match]:
    """One `Match` per non-empty instruction, in order."""
    matches = [match_rules(text) for text in instructions if text.strip()]
    if use_embedding:
        match_embedding(matches)
    return matches


def concept_title(key: str) -> str:
    return CONCEPTS_BY_KEY[key].title
