"""Free TCP ports for the processes the launcher (and the demo) start."""

from __future__ import annotations

import socket
from collections.abc import Collection


def free_port(host: str = "127.0.0.1", avoid: Collection[int] = ()) -> int:
    """A TCP port nobody listens on right now, and not one of `avoid`.

    `avoid` holds ports that are free now but about to be taken (services started next): the
    kernel may well hand one of them out again.
    """
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            sock.bind((host, 0))
            port = int(sock.getsockname()[1])
        if port not in avoid:
            return port
    raise RuntimeError(f"no free TCP port on {host} outside {sorted(avoid)}")


def free_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """`count` different free ports (each probe closes its socket, so repeats can happen)."""
    ports: list[int] = []
    for _ in range(count):
        ports.append(free_port(host, avoid=ports))
    return ports
