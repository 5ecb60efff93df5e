"""``--backend ray``: episodes on Ray actors, on this machine or a cluster, with the local backend's results.

Each of ``--workers`` actors (``--threads`` CPUs each) builds its env and keeps its policy once, and runs episodes
through the same ``runner.run_episode`` as the process pool, so an episode's record is the same whichever backend
ran it (timings aside). The driver puts each checkpoint's files in Ray's object store once (``ray.put``), as bytes:
actors on other hosts need no copy of the checkpoint, and each loads it with ``load_policy`` as the local backend's
workers do (no pickled network object passes through the object store). Results come back as they finish; the driver
writes the episode log and returns them sorted by seed, as the local backend does.

Faults: actors restart when their process dies and Ray retries the episode that was running there (``max_restarts``
and ``max_task_retries`` unlimited), so a killed worker loses and duplicates nothing; an episode that raises comes
back as an error naming its seed (``EpisodeError``), not as a hang; after Ctrl-C on the driver the log holds every
finished episode and ``--resume`` finishes the run.

Where: ``--address`` (default ``RAY_ADDRESS``, else a local instance that ``ray.init()`` starts). The headless GL
backend (``MUJOCO_GL``) and the thread count go to each actor when it is made (``worker_env``); a local instance's
workers also import this same source tree (``PYTHONPATH``, inherited from the driver). No Ray runtime environment:
one would keep Ray from using the worker processes it starts ahead of time.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from checkpoints import checkpoint_files, policy_from_files

_STATE: dict[str, Any] = {"actors": None, "key": None, "policies": {}}


class EpisodeError(RuntimeError):
    """An episode raised on a Ray worker; the message names the seed and the error."""


def _ray():
    try:
        import ray
    except ImportError:
        import typer

        raise typer.BadParameter('--backend ray needs ray: pip install ".[ray]"') from None
    return ray


def start(address: str | None, threads: int) -> Any:
    """Connect to (or start) Ray once per process."""
    ray = _ray()
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS")
        if address is None:  # a local instance inherits this environment: its workers import this source tree
            os.environ["PYTHONPATH"] = os.pathsep.join(
                p for p in (str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH")) if p
            )
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        except ConnectionError as e:  # no instance at --address, or its token missing (AuthenticationError)
            import typer

            where = f"--address {address}" if address else "a local Ray instance"
            raise typer.BadParameter(f"{where}: {' '.join(str(e).split())}") from None
    return ray


def worker_env(threads: int) -> dict[str, str]:
    """What each actor sets in its environment before it imports a simulator or torch runs: the headless GL
    backend (the driver's ``MUJOCO_GL``, else EGL) and the thread count. Passed to the actors themselves rather
    than as a Ray runtime environment, which would need worker processes of its own instead of the ones Ray starts
    ahead of time."""
    return {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": str(threads)}


class _Episodes:
    """One Ray actor: runs episodes with ``runner.run_episode``, keeping its env and policies between them."""

    def __init__(self, env_vars: dict[str, str]) -> None:
        for key, value in env_vars.items():
            os.environ.setdefault(key, value)  # a value the worker's host sets itself wins
        self.loaded: set[str] = set()
        import torch  # noqa: F401  (what the first episode would import, while the driver is still preparing)

        import envs  # noqa: F401

        from . import runner  # noqa: F401

    def pid(self) -> int:
        return os.getpid()

    def run(self, job: tuple, files: list) -> dict:
        import ray

        from . import runner

        ckpt, seed = job[1], job[3]
        try:
            if ckpt not in self.loaded:  # the checkpoint from the object store (``files`` wraps its ref: not resolved)
                runner.use_policy(ckpt, policy_from_files(ray.get(files[0])))
                self.loaded.add(ckpt)
            return runner.run_episode(job)
        except Exception as e:  # an episode that raises: its seed and error go back to the driver
            return {"seed": seed, "error": f"{type(e).__name__}: {e}"}


def _actors(ray: Any, workers: int, threads: int) -> list:
    key = (workers, threads)
    if _STATE["key"] != key:
        for a in _STATE["actors"] or []:
            ray.kill(a)
        remote = ray.remote(_Episodes).options(num_cpus=threads, max_restarts=-1, max_task_retries=-1)
        env = worker_env(threads)
        _STATE["actors"], _STATE["key"] = [remote.remote(env) for _ in range(workers)], key
    return _STATE["actors"]


def prepare(workers: int, threads: int, address: str | None = None) -> None:
    """Connect to Ray and make the ``workers`` actors now (``runner.use_backend`` calls it at a command's start):
    Ray starts their processes, which import torch and the envs, while the driver loads and checks the checkpoint;
    ``run_jobs`` then finds them made."""
    _actors(start(address, threads), workers, threads)


def _policy_ref(ray: Any, ckpt: str) -> Any:
    if ckpt not in _STATE["policies"]:
        _STATE["policies"][ckpt] = ray.put(checkpoint_files(ckpt))
    return _STATE["policies"][ckpt]


def run_jobs(jobs: Iterable[tuple], workers: int, threads: int, address: str | None = None) -> Iterator[dict]:
    """Run episode jobs on ``workers`` actors; yield each record as it finishes (any order)."""
    ray = start(address, threads)
    jobs = list(jobs)
    if not jobs:
        return
    actors = _actors(ray, workers, threads)
    refs = {ckpt: [_policy_ref(ray, ckpt)] for ckpt in {j[1] for j in jobs}}
    pending, queue = {}, list(jobs)
    for actor in actors:  # one episode per actor at a time; the next goes to whichever finishes first
        if queue:
            job = queue.pop(0)
            pending[actor.run.remote(job, refs[job[1]])] = actor
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        actor = pending.pop(ready[0])
        rec = ray.get(ready[0])
        if queue:
            job = queue.pop(0)
            pending[actor.run.remote(job, refs[job[1]])] = actor
        if "error" in rec:
            raise EpisodeError(f"seed {rec['seed']}: {rec['error']}")
        yield rec


def actor_pids() -> list[int]:
    """The process ids of the current actors (tests kill one to check that nothing is lost)."""
    ray = _ray()
    return ray.get([a.pid.remote() for a in _STATE["actors"] or []])


__all__ = ["EpisodeError", "actor_pids", "prepare", "run_jobs", "start"]
