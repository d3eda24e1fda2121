"""Where trials run: a local process pool (default) or a Ray cluster (the `cluster` extra).

Both take trial specs as plain dicts and yield one record per trial as it finishes, in
completion order: {"id", "name", "status": "ok" | "failed" | "timeout", "error", "wall_s"
(the trial's own wall time when it finished, else the time since it was submitted),
"executor", "result"}. A trial that raises, kills its worker or runs past the timeout is a
record with its error, never an exception here: the batch goes on.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator
from concurrent.futures import TimeoutError as FutureTimeout

from ..errors import HyperGuiderError
from .trial import run_trial

TrialFn = Callable[[dict], dict]


class ExperimentError(HyperGuiderError):
    """An experiment cannot start (bad options, a missing optional dependency)."""


def _record(spec: dict, status: str, *, error: str = "", wall_s: float, executor: str, result=None):
    from .trial import TrialSpec

    return {
        "id": TrialSpec.from_dict(spec).id,
        "name": spec.get("name", ""),
        "status": status,
        "error": error,
        "wall_s": wall_s,
        "executor": executor,
        "result": result,
    }


def _error_text(exc: BaseException) -> str:
    """One line naming the exception, then the trial's own traceback when it travelled along."""
    head = f"{type(exc).__name__}: {exc}".strip()
    tb = getattr(exc, "traceback", None)  # pebble attaches the remote traceback here
    if tb:
        return f"{head}\n{tb}".rstrip()
    return head


def _timed_call(fn: TrialFn, spec: dict) -> tuple[dict, float]:
    """Run the trial where the executor put it; its result and its own wall time."""
    t0 = time.perf_counter()
    res = fn(spec)
    return res, time.perf_counter() - t0


class LocalExecutor:
    """A pool of `workers` processes (spawned, so no planner thread or lock is inherited);
    a trial past `timeout_s` has its worker killed and replaced."""

    name = "local"

    def __init__(self, workers: int = 2, timeout_s: float | None = None) -> None:
        if workers < 1:
            raise ExperimentError(f"--workers must be at least 1, got {workers}")
        self.workers = int(workers)
        self.timeout_s = timeout_s

    def run(self, specs: list[dict], fn: TrialFn = run_trial) -> Iterator[dict]:
        import pebble

        if not specs:
            return
        ctx = multiprocessing.get_context("spawn")
        pool = pebble.ProcessPool(max_workers=min(self.workers, len(specs)), context=ctx)
        try:
            yield from self._collect(pool, specs, fn)
        except BaseException:
            pool.stop()  # Ctrl-C or a consumer that stopped: end the workers, don't wait
            raise
        finally:
            pool.close()
            pool.join()

    def _collect(self, pool, specs: list[dict], fn: TrialFn) -> Iterator[dict]:
        started = time.perf_counter()
        futures = {
            pool.schedule(_timed_call, args=(fn, spec), timeout=self.timeout_s): spec
            for spec in specs
        }
        pending = set(futures)
        while pending:
            done = {f for f in pending if f.done()}
            if not done:
                time.sleep(0.05)
                continue
            for fut in done:
                pending.discard(fut)
                spec = futures[fut]
                wall = time.perf_counter() - started
                try:
                    res, wall = fut.result()
                except FutureTimeout:
                    yield _record(
                        spec,
                        "timeout",
                        error=f"trial ran past its timeout of {self.timeout_s:g} s",
                        wall_s=wall,
                        executor=self.name,
                    )
                except Exception as exc:  # the trial crashed: record it, go on
                    yield _record(
                        spec,
                        "failed",
                        error=_error_text(exc),
                        wall_s=wall,
                        executor=self.name,
                    )
                else:
                    yield _record(spec, "ok", wall_s=wall, executor=self.name, result=res)


class RayExecutor:
    """Trials as Ray tasks on the cluster at `address` (None: the one this process already
    joined, else a new local one). At most as many trials are in flight as the cluster has
    CPUs, so that a trial's timeout counts from about when it started."""

    name = "ray"

    def __init__(
        self, address: str | None = None, timeout_s: float | None = None, workers: int | None = None
    ) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ExperimentError(
                "--executor ray needs Ray: pip install 'hyperguider[cluster]'"
            ) from None
        self.address = address
        self.timeout_s = timeout_s
        self.workers = workers

    def run(self, specs: list[dict], fn: TrialFn = run_trial) -> Iterator[dict]:
        import ray

        if not specs:
            return
        if not ray.is_initialized():
            ray.init(address=self.address, log_to_driver=False, include_dashboard=False)
        remote = ray.remote(num_cpus=1, max_retries=0)(_timed_call)
        slots = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        queue = list(specs)
        running: dict = {}  # ObjectRef -> (spec, start time)
        while queue or running:
            while queue and len(running) < slots:
                spec = queue.pop(0)
                running[remote.remote(fn, spec)] = (spec, time.perf_counter())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
            now = time.perf_counter()
            for ref in ready:
                spec, t0 = running.pop(ref)
                try:
                    res, wall = ray.get(ref)
                except Exception as exc:
                    cause = getattr(exc, "cause", None) or exc
                    yield _record(
                        spec,
                        "failed",
                        error=_error_text(cause),
                        wall_s=now - t0,
                        executor=self.name,
                    )
                else:
                    yield _record(spec, "ok", wall_s=wall, executor=self.name, result=res)
            if self.timeout_s is None:
                continue
            for ref, (spec, t0) in list(running.items()):
                if now - t0 > self.timeout_s:
                    ray.cancel(ref, force=True)
                    running.pop(ref)
                    yield _record(
                        spec,
                        "timeout",
                        error=f"trial ran past its timeout of {self.timeout_s:g} s",
                        wall_s=now - t0,
                        executor=self.name,
                    )


def make_executor(
    kind: str, *, workers: int = 2, address: str | None = None, timeout_s: float | None = None
):
    """The executor a command line asks for."""
    if kind == "local":
        if address is not None:
            raise ExperimentError("--address needs --executor ray")
        return LocalExecutor(workers, timeout_s)
    if kind == "ray":
        return RayExecutor(address, timeout_s)
    raise ExperimentError(f"unknown executor {kind!r} (local or ray)")
