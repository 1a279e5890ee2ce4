"""The simulator service: live driving over a WebSocket, track geometry, rollouts, evaluation.

`create_app()` builds the FastAPI application; `python -m interpretrt.simulator` serves it with
uvicorn on `INTERPRET_SIMULATOR_HOST` / `INTERPRET_SIMULATOR_PORT`. The protocol and the routes
are described in docs/simulator-api.md.
"""

from __future__ import annotations

from interpretrt.simulator.app import create_app
from interpretrt.simulator.protocol import PROTOCOL_VERSION
from interpretrt.simulator.settings import SimulatorSettings
from interpretrt.simulator.sinks import DemonstrationSink, DirectorySink

__all__ = ["PROTOCOL_VERSION", "DemonstrationSink", "DirectorySink", "SimulatorSettings",
           "create_app"]
