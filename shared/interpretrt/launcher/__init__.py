"""`interpret up`: the whole system as local processes, no Docker.

- `settings`: `LauncherSettings` (`INTERPRET_LAUNCHER_*`): data dir, ports, Redis.
- `redis_server`: find an answering Redis, or start a private redis-server.
- `children`: a child process in its own process group, started and stopped without orphans
  (and sent SIGTERM by the kernel if the launcher dies: `PR_SET_PDEATHSIG`).
- `health`: waiting for a child's health route (or a worker's ping).
- `stack`: which services to start, with which environment, in which order; `run_stack()`.
- `supervision`: a child that exits is restarted alone, with backoff; "failing" after 5 crashes.
- `watchdog`: a process that stops every child's group if the launcher dies (even by SIGKILL).
"""
