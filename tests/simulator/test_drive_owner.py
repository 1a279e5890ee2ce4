"""The owner claim: what the gateway signs (`interpretrt.drive_owner`) the simulator accepts
(`interpretrt.simulator.owners`), and nothing signed otherwise."""

from __future__ import annotations

import pytest

from interpretrt.drive_owner import owner_claim
from interpretrt.simulator.owners import DriveOwner, parse_owner
from interpretrt.simulator.protocol import ProtocolError

SECRET = "the-store-token"


@pytest.mark.parametrize("practice", [False, True])
def test_a_claim_the_gateway_signed_names_its_owner(practice: bool) -> None:
    assert parse_owner(owner_claim(SECRET, 7, practice), SECRET) == DriveOwner(7, practice)


def test_no_claim_is_no_owner() -> None:
    assert parse_owner(None, SECRET) is None


@pytest.mark.parametrize("claim", [
    owner_claim("another-token", 7, False),
    {**owner_claim(SECRET, 7, False), "participant_id": 8},
    {**owner_claim(SECRET, 7, False), "practice": True},
    {**owner_claim(SECRET, 7, False), "signature": 12},
    {"participant_id": 7, "practice": False},
])
def test_a_claim_not_signed_for_what_it_says_is_refused(claim: dict[str, object]) -> None:
    with pytest.raises(ProtocolError) as caught:
        parse_owner(claim, SECRET)
    assert caught.value.code == "bad_owner" and "not signed" in str(caught.value)
