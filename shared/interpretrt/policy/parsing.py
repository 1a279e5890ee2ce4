"""`parse(code)`: `ast.parse` behind one lock per process.

CPython 3.11 keeps the state that turns a parsed tree into `ast` objects per interpreter, not per
thread, so two threads parsing at once can fail with "SystemError: AST constructor recursion
depth mismatch" (python/cpython#106905; a threads-pool restructure worker checks several LLM
replies at once). Parsing a structure takes about a millisecond: waiting for the lock costs
nothing worth measuring. Every parse of a structure's code in our processes goes through here.
"""

from __future__ import annotations

import ast
import threading

_LOCK = threading.Lock()


def parse(code: str) -> ast.Module:
    """`ast.parse(code)`, one thread at a time; raises what `ast.parse` raises."""
    with _LOCK:
        return ast.parse(code)
