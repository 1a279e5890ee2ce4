"""SUS scoring (store.protocol.scores): only ten answered ratings 1-5 give a score."""

from __future__ import annotations

from interpretrt.store.protocol import scores
from interpretrt.store_api import protocol_schemas as p


def test_ten_ratings_give_the_sum_and_the_score() -> None:
    answers: dict[str, p.Answer | None] = {item: 4 for item in p.SUS_ITEMS}
    # odd items count (4 - 1) = 3, even ones (5 - 4) = 1: five of each
    assert scores(answers) == {"sus_sum": 20.0, "sus_score": 50.0}


def test_a_missing_or_out_of_range_rating_gives_no_score() -> None:
    full: dict[str, p.Answer | None] = {item: 3 for item in p.SUS_ITEMS}
    first = p.SUS_ITEMS[0]
    assert scores({**full, first: None}) == {}
    assert scores({**full, first: 6}) == {}
    assert scores({**full, first: "3"}) == {}
    assert scores({**full, first: 3.0}) == {}
