"""A trial function for the pool test of tests/test_experiments.py that dies, hangs or returns,
by name. It lives in a module of its own that imports nothing heavy: each process of the pool
(spawned) imports the function's module, and the test file itself pulls in the CLI, the app
and the planner (seconds per process, four processes)."""

from __future__ import annotations

import os
import time


def misbehave(spec: dict) -> dict:
    if spec["name"] == "dies":
        os._exit(3)
    if spec["name"] == "hangs":
        time.sleep(60)
    return {"seed": spec["seed"]}
