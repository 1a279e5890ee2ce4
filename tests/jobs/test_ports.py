"""Free ports for the launcher: distinct, and never one that is about to be taken."""

from __future__ import annotations

import socket

from interpretrt.launcher.ports import free_port, free_ports


def test_free_ports_are_distinct_and_bindable() -> None:
    ports = free_ports(8)
    assert len(set(ports)) == 8
    for port in ports:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", port))


def test_free_port_avoids_ports_about_to_be_taken() -> None:
    # Ask for many ports while avoiding all earlier answers: none may come back.
    avoid: list[int] = []
    for _ in range(30):
        port = free_port(avoid=avoid)
        assert port not in avoid
        avoid.append(port)
