"""The episode runner: one arm (solver, steps, Falcon or not) of a checkpoint on an env, over seeds, in parallel
processes, each finished episode appended to a JSON-lines log so an interrupted run resumes.

This is the one seam every command runs episodes through (eval, bench, ablate, plots).

Two protocols (``--protocol``): ``success`` (default) ends an episode when the env says it is done (our envs end at
success) or at the task's horizon. ``paper`` is Diffusion Policy's runner, which the paper measured with: a fixed
horizon (``TaskSpec.max_steps``), robomimic and MetaWorld envs not ending at success (``paper_env_kwargs``), and an
env that is done (PushT, BlockPush) no longer stepped while the policy is still called on its last observation until
the horizon, as DP's batched runner does for the envs that finished before the others. Up to the first success
both protocols run the same episode (same seeds, same draws), so success agrees, and so does the score where success
caps it (robomimic's sparse reward, PushT, BlockPush; not MetaWorld's shaped reward); NFE per decision differs,
averaged over every decision of the horizon.
"""

from __future__ import annotations

import json
import os
import re
import resource
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .pool import worker_pool

PROTOCOLS = ("success", "paper")

DECISION_KEYS = (
    "nfe",
    "nfe_denoise",
    "nfe_score",
    "score_batch",
    "start_index",
    "start_timestep",
    "source_step",
    "explored",
    "empty_candidates",
    "candidates",
    "min_distance",
    "latency_ms",
    "falcon_ms",
    "score_net_ms",
    "step",
)


@dataclass
class RunSpec:
    """One arm of an evaluation: solver, steps and Falcon parameters (None = plain)."""

    solver: str
    steps: int | None
    falcon: dict | None
    label: str = ""
    extra: dict = field(default_factory=dict)  # reset_to_state, env_kwargs, max_steps, action_steps, protocol
    warm: dict | None = None  # a WarmStartConfig as a dict: the warm-start baseline

    @property
    def key(self) -> str:
        """Identity of the arm (the label is only for display); ``run_key`` adds the env, weights and protocol."""
        d = {"solver": self.solver, "steps": self.steps, "falcon": self.falcon}
        if self.warm:
            d["warm"] = self.warm
        if self.extra:
            d["extra"] = self.extra
        return json.dumps(d, sort_keys=True)


def run_key(env_name: str, ckpt: str | Path, spec: RunSpec) -> str:
    """Identity of an arm's episodes in a resumable log: the arm, the env, the checkpoint's content hash and the
    protocol, so a log is never resumed into another env's, checkpoint's or protocol's report."""
    from checkpoints import checkpoint_digest

    d = json.loads(spec.key)
    d.update(env=env_name, checkpoint=checkpoint_digest(ckpt), protocol=spec.extra.get("protocol", "success"))
    return json.dumps(d, sort_keys=True)


def read_log(log: Path, key: str, seeds: list[int]) -> tuple[dict[int, dict], int]:
    r"""The episodes of run ``key`` on ``seeds`` in a JSON-lines log, and how many lines could not be read
    (cut by an interruption, or not an episode record); other runs' lines are left alone.

    >>> import tempfile
    >>> log = Path(tempfile.mkdtemp()) / "l.jsonl"
    >>> _ = log.write_text('{"run": "a", "episode": {"seed": 1}}\n{"run": "b", "episode": {"seed": 1}}\n[1]\n{"ru')
    >>> read_log(log, "a", [1, 2])
    ({1: {'seed': 1}}, 2)
    """
    done, bad = {}, 0
    with log.open("rb") as fh:
        for raw in fh:
            try:
                rec = json.loads(raw)
                ok = isinstance(rec, dict) and isinstance(rec.get("episode"), dict)
                seed = rec["episode"].get("seed") if ok else None
                ok = ok and isinstance(rec.get("run"), str) and isinstance(seed, int) and not isinstance(seed, bool)
            except (json.JSONDecodeError, UnicodeDecodeError):
                ok = False
            if not ok:
                bad += 1
            elif rec["run"] == key and seed in seeds:
                done[seed] = rec["episode"]
    return done, bad


def move_aside(log: Path) -> Path | None:
    """Rename an existing ``log`` to the first free ``log.N.bak`` (never delete a run's episodes); None if absent."""
    if not log.exists():
        return None
    n = 1
    while (dest := log.with_name(f"{log.name}.{n}.bak")).exists():
        n += 1
    log.rename(dest)
    return dest


_CACHE: dict = {}
BACKENDS = ("local", "ray")
BACKEND: dict[str, str | None] = {"name": "local", "address": None}  # set once per command by ``use_backend``


def resolve_threads(workers: int, threads: int | None) -> int:
    """``--threads`` if given, else this machine's cores shared out over the ``workers`` (at least 1 each).

    >>> resolve_threads(2, 3), resolve_threads(10**6, None)
    (3, 1)
    """
    return threads or max(1, (os.cpu_count() or 1) // max(1, workers))


def use_backend(
    name: str = "local", address: str | None = None, workers: int | None = None, threads: int | None = None
) -> None:
    """Where this command's episodes run: ``local`` (a process pool here) or ``ray`` (actors on a Ray instance at
    ``address``, default ``RAY_ADDRESS`` or a local one). A one-line error for anything else. Given ``workers``
    (and ``threads``), Ray's actors are made now, at the command's start: their processes start while the command
    loads and checks its checkpoint, instead of after it.

    >>> use_backend("local"); BACKEND["name"]
    'local'
    """
    if name not in BACKENDS:
        import typer

        raise typer.BadParameter(f"--backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    if address and name != "ray":
        import typer

        raise typer.BadParameter("--address is for --backend ray")
    BACKEND.update(name=name, address=address)
    if name == "ray" and workers is not None:
        from .ray_backend import prepare

        prepare(workers, resolve_threads(workers, threads), address)


_REPORTED: set[tuple[str, int]] = set()


def use_policy(ckpt: str, policy: Any) -> None:
    """Make ``policy`` the one episodes of ``ckpt`` use in this process (a Ray actor's, from the object store),
    after the warm-up call that a fresh process pays outside the timed decisions."""
    import torch

    from wrappers import PolicySpec

    spec = PolicySpec.of(policy)
    with torch.inference_mode():  # the first call of a fresh process pays torch's lazy set-up: not timed
        for batch in (1, 8):
            obs = torch.zeros(batch, spec.obs_steps, spec.obs_dim)
            lat = torch.zeros(batch, spec.horizon, spec.latent_dim)
            policy.predict_noise(obs, lat, torch.zeros(batch, dtype=torch.long))
    _CACHE[ckpt] = policy


def _load(ckpt: str):
    if ckpt not in _CACHE:
        from checkpoints import load_policy

        use_policy(ckpt, load_policy(ckpt))
    return _CACHE[ckpt]


_ENV: dict = {}  # the last env this process made, reused by its next episode with the same settings


def _env(task, protocol: str, render_mode: str | None, kwargs: dict):
    """The task's env for an episode, reused from this process's previous episode when its settings are the same.

    Building a robosuite env costs seconds (its MuJoCo model is compiled), more than a short episode; every env here
    resets to the same scene and dynamics from a seed whatever ran before (``tests/test_env_reuse.py`` checks that a
    reused env gives the episode a fresh one gives). One env is kept per process: another setting closes it first.
    """
    key = (task.name, protocol, render_mode, json.dumps(kwargs, sort_keys=True))
    if key not in _ENV:
        for old in _ENV.values():
            old.close()  # frees the simulator (robosuite / mujoco) before the next one is built
        _ENV.clear()
        _ENV[key] = task.make_env(protocol, render_mode=render_mode, **kwargs)
    return _ENV[key]


VIDEO_FORMATS = ("gif", "mp4")


@dataclass(frozen=True)
class Video:
    """Where ``--video`` writes one file per episode, and in which format (``gif``, or ``mp4`` through ffmpeg)."""

    folder: str
    format: str = "gif"

    def path(self, env_name: str, label: str, seed: int) -> Path:
        """``FOLDER/ENV_LABEL_SEED.FORMAT``, a flat name whatever the env or arm is called.

        >>> Video("videos", "mp4").path("metaworld/hammer-v3", "ddim-10 + Falcon", 100000).as_posix()
        'videos/metaworld-hammer-v3_ddim-10-falcon_100000.mp4'
        """

        def flat(text: str) -> str:
            return re.sub(r"[^a-z0-9.]+", "-", text.lower()).strip("-")

        return Path(self.folder) / f"{flat(env_name)}_{flat(label)}_{seed}.{self.format}"


def save_video(frames: list, path: Path, fps: float) -> None:
    """Write rendered frames [H, W, 3] as a looping GIF or an H.264 MP4 (``path``'s suffix) at ``fps``."""
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".mp4":
        imageio.mimsave(path, frames, fps=fps, macro_block_size=1)  # the frame size as rendered (even sizes)
    else:
        imageio.mimsave(path, frames, duration=1000 / fps, loop=0)  # GIF frame duration in ms


def run_episode(job: tuple) -> dict:
    """One episode (runs in a worker process): returns its record with per-decision stats."""
    import torch

    import envs  # noqa: F401  (registers the envs)
    from wrappers import FalconActionChunkWrapper, FalconConfig, WarmStartConfig

    from .registry import get_task

    env_name, ckpt, spec_d, seed, threads, video = job
    torch.set_num_threads(threads)
    spec = RunSpec(**spec_d)
    task = get_task(env_name)
    policy = _load(ckpt)
    falcon = FalconConfig(**spec.falcon) if spec.falcon else None
    warm = WarmStartConfig(**spec.warm) if spec.warm else None
    agent = FalconActionChunkWrapper(
        policy, spec.solver, spec.steps, falcon=falcon, seed=seed, warm_start=warm,
        action_steps=spec.extra.get("action_steps"), stats_window=None,  # the episode's every decision
    )  # fmt: skip
    protocol = spec.extra.get("protocol", "success")
    paper = protocol == "paper"
    env_kwargs = dict(spec.extra.get("env_kwargs", {}))
    if policy.config.get("abs_action"):
        env_kwargs["abs_action"] = True  # Diffusion Policy's *_abs checkpoints command absolute positions
    env = _env(task, protocol, "rgb_array" if video else None, env_kwargs)
    options = {"reset_to_state": spec.extra["reset_to_state"]} if "reset_to_state" in spec.extra else None
    obs, info = env.reset(seed=seed, options=options)
    agent.reset(seed=seed)
    frames = [env.render()] if video else None
    rewards, success, done, actions, t0 = [0.0], False, False, 0, time.perf_counter()
    success_step = None
    path = [info["pos_agent"].tolist()] if "pos_agent" in info else []
    for _ in range(spec.extra.get("max_steps", task.max_steps)):
        action = agent.act(obs)
        actions += 1
        if done:  # paper protocol: a done env is not stepped again; the policy still runs until the horizon
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(float(reward))
        success = success or bool(info.get("is_success", False))
        if success and success_step is None:
            success_step = len(rewards) - 1  # env steps taken when the success flag first rose
        if "pos_agent" in info:
            path.append(info["pos_agent"].tolist())
        if frames is not None:
            frames.append(env.render())
        if terminated or truncated:
            if not paper:
                break
            done = True
    wall = time.perf_counter() - t0
    if frames is not None:
        fps = float(env.metadata.get("render_fps") or 10)
        save_video(frames, video.path(env_name, spec.label or spec.solver, seed), fps)
    decisions = [{k: d.get(k) for k in DECISION_KEYS} for d in agent.decision_stats]
    extra = task.outcome(rewards, info) if task.outcome else {}
    success = bool(extra.get(task.success_name, success))
    return {
        "seed": seed,
        "score": task.score(rewards),
        "success": success,
        **extra,
        "steps": len(rewards) - 1,
        "actions": actions,  # policy steps: = steps, and up to the horizon under the paper protocol
        "success_step": success_step,
        "wall_s": wall,
        "buffer_bytes": agent.buffer_bytes,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "path": path,
        "decisions": decisions,
    }


def run_arm(
    env_name: str,
    ckpt: str,
    spec: RunSpec,
    seeds: list[int],
    workers: int,
    log: Path | None,
    resume: bool,
    video: Video | None,
    progress=None,
    threads: int | None = None,
) -> list[dict]:
    """Run ``spec`` on ``seeds``; finished episodes go to the JSON-lines ``log`` as they end (resumable)."""
    done: dict[int, dict] = {}
    key = run_key(env_name, ckpt, spec)
    if log is not None and resume and log.exists():
        done, bad = read_log(log, key, seeds)
        if bad and (str(log), bad) not in _REPORTED:  # once per log, not once per arm that reads it
            from .ui import console

            _REPORTED.add((str(log), bad))
            console.print(f"{log}: skipped {bad} unreadable line(s) (cut by an interruption, or not an episode record)")
    todo = [s for s in seeds if s not in done]
    threads = resolve_threads(workers, threads)
    jobs = [(env_name, ckpt, spec.__dict__, s, threads, video) for s in todo]
    task_id = progress.add_task(spec.label, total=len(seeds), completed=len(done)) if progress else None
    fh = log.open("a") if log is not None else None
    if fh and log.stat().st_size and not log.read_bytes().endswith(b"\n"):
        fh.write("\n")  # the last line was cut by an interruption: start a new one

    def finish(rec: dict) -> None:
        done[rec["seed"]] = rec
        if fh:
            fh.write(json.dumps({"run": key, "episode": rec}) + "\n")
            fh.flush()
        if progress:
            progress.advance(task_id)

    try:
        if BACKEND["name"] == "ray":
            from .ray_backend import run_jobs

            for rec in run_jobs(jobs, workers, threads, BACKEND["address"]):
                finish(rec)
        elif workers <= 1 or len(jobs) <= 1:
            for j in jobs:
                finish(run_episode(j))
        else:
            with worker_pool(workers) as pool:
                for rec in pool.imap_unordered(run_episode, jobs):
                    finish(rec)
    finally:
        if fh:
            fh.close()
    return [done[s] for s in seeds]
