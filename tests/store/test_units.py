"""The store's pure parts: the balanced assignment, join codes, settings, the error mapping."""

from __future__ import annotations

import pytest

from interpretrt.store.assignment import condition_for
from interpretrt.store.join_codes import (
    hash_token,
    new_join_code,
    new_token,
    normalise_join_code,
)
from interpretrt.store.settings import StoreSettings
from interpretrt.store_api import errors


def test_alternate_assignment_alternates() -> None:
    conditions = [condition_for(i, "alternate", 4, seed=0) for i in range(6)]
    assert conditions == ["interpret", "baseline"] * 3
    assert condition_for(0, "alternate", 4, seed=1) == "baseline"


@pytest.mark.parametrize("block_size", [2, 4, 6])
def test_blocked_assignment_stays_balanced(block_size: int) -> None:
    difference_bound = block_size // 2
    for seed in range(20):
        conditions = [condition_for(i, "blocked", block_size, seed) for i in range(60)]
        running = 0
        for index, condition in enumerate(conditions, start=1):
            running += 1 if condition == "interpret" else -1
            assert abs(running) <= difference_bound
            if index % block_size == 0:
                assert running == 0, f"groups differ after a full block (seed {seed})"


def test_blocked_assignment_is_seeded_and_not_a_fixed_pattern() -> None:
    first = [condition_for(i, "blocked", 4, seed=11) for i in range(40)]
    assert first == [condition_for(i, "blocked", 4, seed=11) for i in range(40)]
    orders = {tuple(condition_for(i, "blocked", 4, seed) for i in range(4)) for seed in range(30)}
    assert len(orders) > 1


def test_assignment_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="scheme"):
        condition_for(0, "random", 4, 0)
    with pytest.raises(ValueError, match="even"):
        condition_for(0, "blocked", 3, 0)


def test_join_codes_read_back_as_people_type_them() -> None:
    code = new_join_code()
    assert len(code) == 9 and code[4] == "-"
    assert normalise_join_code(code.lower().replace("-", " ")) == code
    assert normalise_join_code(code.replace("-", "")) == code
    assert normalise_join_code("ABCD-EFG0") is None  # 0 is not in the alphabet (looks like O)
    assert normalise_join_code("ABC") is None


def test_tokens_are_random_and_hashed() -> None:
    token = new_token()
    assert token != new_token() and len(token) >= 40
    digest = hash_token(token)
    assert len(digest) == 64 and token not in digest and digest == hash_token(token)


def test_settings_read_both_database_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("INTERPRET_DATABASE_URL", raising=False)
    monkeypatch.setenv("DATABASE_URL", "postgresql://u@h/plain")
    assert StoreSettings().database_url == "postgresql://u@h/plain"
    monkeypatch.setenv("INTERPRET_DATABASE_URL", "sqlite:///ours.db")
    assert StoreSettings().database_url == "sqlite:///ours.db"


def test_settings_refuse_the_default_token_in_production(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("INTERPRET_STORE_ENVIRONMENT", "production")
    monkeypatch.delenv("INTERPRET_STORE_TOKEN", raising=False)
    with pytest.raises(ValueError, match="INTERPRET_STORE_TOKEN"):
        StoreSettings()
    monkeypatch.setenv("INTERPRET_STORE_TOKEN", "a-long-secret-token")
    assert StoreSettings().token.get_secret_value() == "a-long-secret-token"


@pytest.mark.parametrize(("status", "cls"), [(401, errors.Unauthorized), (404, errors.NotFound),
                                             (409, errors.Conflict), (422, errors.InvalidInput),
                                             (413, errors.InvalidInput),
                                             (503, errors.Unavailable)])
def test_statuses_map_to_the_exception_hierarchy(status: int, cls: type) -> None:
    error = errors.error_for_status(status, "some_code", "what went wrong", {"x": 1})
    assert isinstance(error, cls) and isinstance(error, errors.StoreError)
    assert (error.status, error.code, error.message, error.details) == (
        status, "some_code", "what went wrong", {"x": 1})


def test_client_module_exports() -> None:
    from interpretrt.store_api import client

    assert set(client.__all__) == {"AsyncStoreClient", "StoreClient", "StoreClientSettings",
                                   "StoreError", "TOKEN_HEADER"}


def test_store_api_exports_the_clients_and_errors_only() -> None:
    import subprocess
    import sys

    import interpretrt.store_api as store_api

    assert set(store_api.__all__) == {"AsyncStoreClient", "Conflict", "InvalidInput", "NotFound",
                                      "StoreClient", "StoreClientSettings", "StoreError",
                                      "Unauthorized", "Unavailable"}
    assert all(hasattr(store_api, name) for name in store_api.__all__)
    assert issubclass(store_api.Conflict, store_api.StoreError)
    # A client (gateway, worker, simulator) must not pay for the server's imports nor torch's.
    probe = ("import sys, interpretrt.store_api, interpretrt.store_api.schemas, "
             "interpretrt.store_api.protocol_schemas; print(sorted(m for m in "
             "('sqlalchemy', 'fastapi', 'alembic', 'torch', 'interpretrt.store') "
             "if m in sys.modules))")
    output = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True).stdout.strip()
    assert output == "[]"
