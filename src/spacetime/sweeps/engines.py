"""Where a sweep's points are solved: this process, a pool of local processes, or a Ray cluster.

Each engine takes ``Job``s (``sweep.point``) and gives back their answers as they finish; the
driver (``sweep.run``) decides what to submit next and writes every result. Ray is the engine
across machines: nothing here schedules work between them. Ray ships the package to its workers
as a runtime environment (``py_modules``), the scenes go as the tasks' arguments, and a
character's model file as the runtime environment's working folder.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
from pathlib import Path

from spacetime.sweeps.axes import SweepError
from spacetime.sweeps.point import THREAD_VARIABLES, Job, one_thread, run


class InProcess:
    """One point at a time, in this process (the sweep's own Ctrl-C stops the solve)."""

    name = "in-process"
    capacity = 1

    def __init__(self):
        self.queue: list[Job] = []

    def submit(self, job: Job) -> None:
        self.queue.append(job)

    def busy(self) -> int:
        return len(self.queue)

    def wait(self) -> list[dict]:
        return [run(self.queue.pop(0))] if self.queue else []

    def close(self, cancel: bool = False) -> None:
        self.queue.clear()


def _pool_start() -> None:
    one_thread()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver stops the workers (the terminal's Ctrl-C reaches all)
    import spacetime.pipeline  # noqa: F401
    import spacetime.sweeps.point  # noqa: F401  (the solver stack loads once per worker, not per point)


class Pool:
    """``workers`` local processes (spawned: none inherits the driver's threads), one point each
    at a time, each on one thread."""

    name = "local processes"

    def __init__(self, workers: int):
        self.capacity = workers
        ctx = multiprocessing.get_context("spawn")
        self.pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_start)
        self.futures: dict = {}  # future: the point's index

    def submit(self, job: Job) -> None:
        self.futures[self.pool.submit(run, job)] = job.index

    def busy(self) -> int:
        return len(self.futures)

    def wait(self) -> list[dict]:
        done, _ = cf.wait(self.futures, timeout=0.25, return_when=cf.FIRST_COMPLETED)
        out = []
        for f in done:
            index = self.futures.pop(f)
            try:
                out.append(f.result())
            except cf.process.BrokenProcessPool as e:
                raise SweepError(f"a worker process died ({e}); the points finished so far are saved") from None
            except Exception as e:  # the job or its answer did not cross the process boundary
                out.append(lost(index, f"{type(e).__name__}: {e}"))
        return out

    def close(self, cancel: bool = False) -> None:
        if cancel:  # the workers' solves are the driver's to stop: their last iterates are not kept
            for p in list(getattr(self.pool, "_processes", {}).values()):
                try:
                    p.terminate()
                except (OSError, AttributeError):
                    pass
        self.pool.shutdown(wait=True, cancel_futures=cancel)


def _reachable(address: str, seconds: float = 3.0) -> None:
    """A SweepError unless ``host:port`` answers (ray.init would wait minutes for an address where
    no cluster is); "auto" and other forms are Ray's to resolve."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        with socket.create_connection((host, int(port)), timeout=seconds):
            pass
    except OSError as e:
        raise SweepError(
            f"--ray {address}: cannot connect to a Ray cluster there ({e.strerror or e}); start one with "
            "`ray start --head` and give its address (host:port), or auto"
        ) from None


def _ray_run(job: Job) -> dict:
    one_thread()
    return run(job)


class Ray:
    """The points as Ray tasks (one CPU each) on the cluster at ``address`` ("auto": the one
    running on this machine)."""

    name = "ray"

    def __init__(self, address: str, working_dir: Path | None = None):
        try:
            import ray
        except ImportError:
            raise SweepError(
                "--ray needs the ray package: pip install 'ray[default]' (or spacetime[cluster])"
            ) from None
        self.ray = ray
        package = Path(__file__).resolve().parents[1]
        env = {
            "py_modules": [str(package)],
            "env_vars": {v: "1" for v in THREAD_VARIABLES} | {"MUJOCO_GL": "disable"},
        }
        if working_dir is not None:
            env["working_dir"] = str(working_dir)
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        _reachable(address)
        try:
            ray.init(address=address, runtime_env=env, logging_level="ERROR", log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            why = " ".join(str(e).split())[:300]
            raise SweepError(
                f"--ray {address}: cannot connect to a Ray cluster ({why}); start one with `ray start --head` "
                "and give its address (host:port), or auto"
            ) from None
        self.capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.remote = ray.remote(num_cpus=1, max_retries=0)(_ray_run)
        self.refs: dict = {}  # ObjectRef: the point's index

    def submit(self, job: Job) -> None:
        self.refs[self.remote.remote(job)] = job.index

    def busy(self) -> int:
        return len(self.refs)

    def wait(self) -> list[dict]:
        if not self.refs:
            return []
        done, _ = self.ray.wait(list(self.refs), num_returns=1, timeout=0.25)
        out = []
        for ref in done:
            index = self.refs.pop(ref)
            try:
                out.append(self.ray.get(ref))
            except self.ray.exceptions.RayError as e:  # the worker or its node died
                out.append(lost(index, " ".join(str(e).split())[:500]))
        return out

    def close(self, cancel: bool = False) -> None:
        if cancel:
            for ref in self.refs:
                try:
                    self.ray.cancel(ref, force=True)
                except Exception:
                    pass
            self.refs = {}
        self.ray.shutdown()


def lost(index: int, why: str) -> dict:
    """The answer of a point whose worker never answered."""
    row = {"status": "error", "start": "", "reason": f"the worker gave no answer: {why}"}
    return {"index": index, "status": "error", "motion": None, "task_toml": None, "row": row}


def engine(workers: int = 1, ray: str | None = None, working_dir: Path | None = None):
    """The engine the options name: Ray at an address, else ``workers`` local processes (1: this
    process)."""
    if ray is not None:
        return Ray(ray, working_dir)
    if workers < 1:
        raise SweepError(f"--workers must be at least 1, got {workers}")
    return InProcess() if workers == 1 else Pool(workers)


def wait_some(eng) -> list[dict]:
    """The next finished answers (waits for at least one while any point is out: each engine's
    ``wait`` blocks a quarter of a second at most)."""
    while eng.busy():
        got = eng.wait()
        if got:
            return got
    return []
