"""`interpret up`: the whole system as local processes, no Docker.

- `settings`: `LauncherSettings` (`INTERPRET_LAUNCHER_*`): data dir, ports, Redis.
- `redis_server`: find an answering Redis, or start a private redis-server.
- `children`: a child process in its own process group, started and stopped without orphans.
- `health`: waiting for a child's health route (or a worker's ping).
- `stack`: which services to start, with which environment, in which order; `run_stack()`.
"""
