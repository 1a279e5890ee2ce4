"""`python -m interpretrt.simulator`: serve the simulator with uvicorn (host, port: settings)."""

from __future__ import annotations


def main() -> None:
    import uvicorn

    from interpretrt.settings_check import refusal_exits, warn_unknown_variables
    from interpretrt.simulator.app import create_app
    from interpretrt.simulator.settings import SimulatorSettings

    with refusal_exits():
        settings = SimulatorSettings()
    warn_unknown_variables()
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level=settings.log_level)


# The guard matters: evaluation workers are spawned, and spawn re-imports the main module.
if __name__ == "__main__":
    main()
