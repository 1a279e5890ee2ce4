"""`interpret demo`: the paper's teaching loop, driven headless through the public REST API.

- `api`: small synchronous clients of the gateway (experimenter and participant) and an SSE
  reader.
- `plan`: what the scripted teachers say and drive in each round (data, not code paths).
- `runner`: `run_demo(...)`: find or start a system, run the rounds for one participant per
  condition, test, submit, evaluate, print the comparison.

Nothing here reaches past the gateway: every instruction, demonstration, job and result goes
through `/api/v1`, exactly as a browser would send it.
"""
