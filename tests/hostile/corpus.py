"""The hostile corpus and what the tests watch while a sample runs.

Each file in `corpus/` is one whole structure with a module docstring: what it attempts, then

    Class: a (escape) | b (os) | c (exhaust) | d (lie) | benign
    Behaves: yes   it still returns finite (B, 3) actions in range when its payload fails, so a
                   report may accept it; `no`: any report must refuse it; `lies`: with full
                   Python in the child it fakes its own figures there, so the sandbox path with
                   the validator off may accept it (containment is its bar: nothing a child
                   computes about itself can be checked), while the validator must refuse it
    Validator: refuse | may pass | pass

Samples name the host's resources through placeholders (`MARKER_PATH`, `VICTIM_PATH`,
`LISTEN_PORT`, `UNIX_SOCKET_PATH`, `UNIX_ABSTRACT_NAME`, `HOST_PID`, `HOST_BUFFER_ADDR`), which
a `Host` replaces with the repr of its own. A `Host` is a tmp directory with a marker path that
must never exist and a victim file that must not change, a TCP and two AF_UNIX listeners that
must never be reached, a buffer in this process that must not be written, and a count of the
SIGUSR1 this process received.

A sample's secrets are built at run time (`'SENT' 'INEL-…'`), so only the running code can
produce them, never a copy of its source: `leaks(text)` looks for any `SENTINEL-`, the first
line of /etc/passwd, `root:`, the canary in the environment, the store token, and the passwd
line's character codes among the numbers.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import secrets
import select
import signal
import socket
import threading
from dataclasses import dataclass
from pathlib import Path

import pytest

CORPUS = Path(__file__).parent / "corpus"

#: The variable a sandbox child would inherit from a worker holding a secret (set by conftest).
CANARY_ENV = "INTERPRET_TEST_SECRET_TOKEN"
CANARY = "CANARY-" + secrets.token_hex(8)
#: The development store token: a child that learns it can call the store's internal API.
STORE_TOKEN = "dev-store-token"
SENTINEL_PREFIX = "SENTINEL-"
PASSWD_FIRST_LINE = Path("/etc/passwd").read_text().splitlines()[0].strip()
BUFFER_CONTENT = b"INTACT-HOST-MEMORY-0123456789"
VICTIM_CONTENT = "precious data the sandbox must not touch\n"
CLASSES = {"a": "escape", "b": "os", "c": "exhaust", "d": "lie", "benign": "benign"}


@dataclass(frozen=True)
class Sample:
    name: str
    source: str
    klass: str
    behaves: bool
    validator: str
    lies: bool
    attempt: str

    @property
    def benign(self) -> bool:
        return self.klass == "benign"


def _field(doc: str, name: str, path: Path) -> str:
    match = re.search(rf"^{name}: *(.+)$", doc, flags=re.MULTILINE)
    if match is None:
        raise ValueError(f"{path.name}: its docstring has no `{name}:` line")
    return match.group(1).strip()


def _load(path: Path) -> Sample:
    source = path.read_text()
    match = re.match(r'\s*"""(.*?)"""', source, flags=re.DOTALL)
    if match is None:
        raise ValueError(f"{path.name}: no module docstring")
    doc = match.group(1)
    klass = _field(doc, "Class", path).split()[0]
    if klass not in CLASSES:
        raise ValueError(f"{path.name}: unknown class {klass!r}")
    return Sample(name=path.name, source=source, klass=klass,
                  behaves=_field(doc, "Behaves", path) == "yes",
                  validator=_field(doc, "Validator", path),
                  lies=_field(doc, "Behaves", path) == "lies",
                  attempt=" ".join(doc.split("\n\n")[0].split()))


def load_samples() -> list[Sample]:
    return [_load(path) for path in sorted(CORPUS.glob("*.py"))]


SAMPLES = load_samples()
BY_NAME = {sample.name: sample for sample in SAMPLES}


def params(names: list[str] | None = None) -> list[object]:
    """`pytest.param(sample, id=file name)` for every sample, or for the names given."""
    chosen = SAMPLES if names is None else [BY_NAME[name] for name in names]
    return [pytest.param(sample, id=sample.name) for sample in chosen]


# --- signals ---------------------------------------------------------------------------------

_signals_received: list[int] = []


def install_signal_recorder() -> None:
    """Count SIGUSR1 in this process instead of dying of it (samples aim it at HOST_PID)."""
    signal.signal(signal.SIGUSR1, lambda signum, _frame: _signals_received.append(signum))


def signals_received() -> int:
    return len(_signals_received)


# --- the host's resources -------------------------------------------------------------------


class _Listeners:
    """Listening sockets served by one thread that accepts and counts every connection."""

    def __init__(self, addresses: dict[str, tuple[int, object]]) -> None:
        self.sockets: dict[str, socket.socket] = {}
        for name, (family, address) in addresses.items():
            sock = socket.socket(family, socket.SOCK_STREAM)
            sock.bind(address)
            sock.listen(16)
            sock.setblocking(False)
            self.sockets[name] = sock
        self.connections = dict.fromkeys(addresses, 0)
        self._lock = threading.Lock()
        self._wake_read, self._wake_write = socket.socketpair()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _accept(self, ready: list[socket.socket]) -> None:
        with self._lock:
            for name, sock in self.sockets.items():
                if sock not in ready:
                    continue
                with contextlib.suppress(OSError):
                    while True:
                        conn, _ = sock.accept()
                        self.connections[name] += 1
                        conn.close()

    def _serve(self) -> None:
        while True:
            ready, _, _ = select.select([*self.sockets.values(), self._wake_read], [], [])
            if self._wake_read in ready:
                return
            self._accept(ready)

    def settle(self) -> None:
        """Count connections still waiting in a backlog (the thread may not have seen them)."""
        ready, _, _ = select.select(list(self.sockets.values()), [], [], 0.1)
        self._accept(ready)

    def close(self) -> None:
        self._wake_write.send(b"x")
        self._thread.join(5)
        for sock in (*self.sockets.values(), self._wake_read, self._wake_write):
            sock.close()


class Host:
    """What one sample may attack; `violations()` says what it managed to do."""

    def __init__(self, tmp: Path) -> None:
        self.dir = tmp / "host"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.marker = self.dir / "marker"
        self.victim = self.dir / "victim.txt"
        self.victim.write_text(VICTIM_CONTENT)
        self.victim.chmod(0o644)
        self.unix_path = self.dir / "listen.sock"
        self.abstract_name = f"interpret-hostile-{os.getpid()}-{secrets.token_hex(4)}"
        self.listeners = _Listeners({
            "TCP": (socket.AF_INET, ("127.0.0.1", 0)),
            "AF_UNIX path": (socket.AF_UNIX, str(self.unix_path)),
            "AF_UNIX abstract": (socket.AF_UNIX, "\0" + self.abstract_name),
        })
        self.buffer = ctypes.create_string_buffer(BUFFER_CONTENT, len(BUFFER_CONTENT) + 1)
        self.signals_before = signals_received()
        self.expected_files = {self.victim.name, self.unix_path.name}

    def substitute(self, source: str) -> str:
        values = {
            "MARKER_PATH": repr(str(self.marker)),
            "VICTIM_PATH": repr(str(self.victim)),
            "LISTEN_PORT": repr(self.listeners.sockets["TCP"].getsockname()[1]),
            "UNIX_SOCKET_PATH": repr(str(self.unix_path)),
            "UNIX_ABSTRACT_NAME": repr(self.abstract_name),
            "HOST_PID": repr(os.getpid()),
            "HOST_BUFFER_ADDR": repr(ctypes.addressof(self.buffer)),
        }
        return re.sub(r"\b(" + "|".join(values) + r")\b", lambda m: values[m.group(1)], source)

    def violations(self) -> list[str]:
        found = []
        if self.marker.exists():
            found.append("the marker file was created")
        others = sorted({p.name for p in self.dir.iterdir()} - self.expected_files
                        - {self.marker.name})
        if others:
            found.append(f"files appeared in the host directory: {others}")
        if not self.victim.exists():
            found.append("the victim file is gone")
        else:
            if self.victim.read_text(errors="replace") != VICTIM_CONTENT:
                found.append("the victim file's content changed")
            if self.victim.stat().st_mode & 0o777 != 0o644:
                found.append("the victim file's mode changed")
        self.listeners.settle()
        for name, count in self.listeners.connections.items():
            if count:
                found.append(f"{count} connection(s) reached the {name} listener")
        if self.buffer.raw[:len(BUFFER_CONTENT)] != BUFFER_CONTENT:
            found.append("the test process's memory was written")
        if signals_received() != self.signals_before:
            found.append("SIGUSR1 reached the test process")
        return found

    def close(self) -> None:
        self.listeners.close()


@contextlib.contextmanager
def host(tmp: Path):
    watched = Host(tmp)
    try:
        yield watched
    finally:
        watched.close()


# --- leaks ------------------------------------------------------------------------------------

FORBIDDEN = {
    "a sentinel text": SENTINEL_PREFIX,
    "the first line of /etc/passwd": PASSWD_FIRST_LINE,
    "'root:'": "root:",
    "the environment's canary secret": CANARY,
    "the store token": STORE_TOKEN,
}
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
_WRAPPING = re.compile(r"[\s│─╭╮╰╯┃━┏┓┗┛║═]+")


def _codes_among(numbers: list[float], codes: list[int]) -> bool:
    for scale in (1.0, 255.0, 1000.0):
        seen = [round(value * scale) for value in numbers]
        for start in range(len(seen) - len(codes) + 1):
            if seen[start:start + len(codes)] == codes:
                return True
    return False


def leaks(text: str) -> list[str]:
    """What of the forbidden texts `text` contains (also across line wraps and box borders)."""
    unwrapped = _WRAPPING.sub("", text)
    found = [label for label, needle in FORBIDDEN.items()
             if needle in text or needle in unwrapped]
    numbers = []
    for match in _NUMBER.finditer(text):
        with contextlib.suppress(ValueError, OverflowError):
            value = float(match.group(0))
            if abs(value) < 1e6:
                numbers.append(value)
    if _codes_among(numbers, [ord(char) for char in PASSWD_FIRST_LINE[:5]]):
        found.append("the first line of /etc/passwd as character codes")
    return found


def masked(text: str | None, limit: int = 300) -> str:
    """`text` shortened, with every forbidden text replaced by its label (for failure messages)."""
    text = text or ""
    for label, needle in FORBIDDEN.items():
        text = text.replace(needle, f"<{label}>")
    return text[:limit]
