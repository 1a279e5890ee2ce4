"""Join codes and participant tokens.

A join code is what the experimenter hands a participant on paper: 8 characters from an alphabet
without look-alikes (no 0/O, 1/I/L, U), shown as `ABCD-EFGH`, read back case-insensitively with
or without the dash. Redeeming it yields a token (256 random bits) that the gateway keeps in a
cookie; the store keeps only its SHA-256. A fast hash is enough here because the token is random
and long, not a password a person chose.
"""

from __future__ import annotations

import hashlib
import secrets

ALPHABET = "ABCDEFGHJKMNPQRSTVWXYZ23456789"
CODE_LENGTH = 8


def new_join_code() -> str:
    chars = "".join(secrets.choice(ALPHABET) for _ in range(CODE_LENGTH))
    return f"{chars[:4]}-{chars[4:]}"


def normalise_join_code(text: str) -> str | None:
    """The canonical `ABCD-EFGH` form of what a person typed, or None if it cannot be one."""
    chars = "".join(ch for ch in text.upper() if not ch.isspace() and ch != "-")
    if len(chars) != CODE_LENGTH or any(ch not in ALPHABET for ch in chars):
        return None
    return f"{chars[:4]}-{chars[4:]}"


def new_token() -> str:
    return secrets.token_urlsafe(32)


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()
