"""What the commands share between options and runs: solver names and steps, checked checkpoints, Falcon parameters.

Every function turns a user mistake into a one-line usage error (Typer's exit code 2), never a traceback.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from .pool import worker_pool
from .registry import cli_name, get_task
from .ui import console, progress_bar

FALCON_PARAMS = (
    "epsilon",
    "delta",
    "k_min",
    "buffer_size",
    "kappa",
    "shift",
    "score_stride",
    "max_scored",
    "recent_only",
)


def solver_key(name: str, option: str = "--solver") -> str:
    """The canonical solver name for a user's ``name`` (an alias or any case), or a usage error.

    >>> solver_key("DPMSolver")
    'dpmsolver++'
    """
    from wrappers.solvers import solver_info

    try:
        return solver_info(name).name
    except ValueError as e:
        raise typer.BadParameter(f"{option}: {e}") from None


def parse_solvers(text: str) -> list[str]:
    """``"ddpm,ddim,dpmsolver"`` -> canonical names, in order (``--solvers`` of the benchmarks)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise typer.BadParameter(f"--solvers needs at least one solver name, got {text!r}")
    return [solver_key(n, "--solvers") for n in names]


def solver_steps(solver: str, policy: Any, steps: int | None = None) -> int:
    """The step count of a run: ``steps``, or the registry's default for ``solver`` on ``policy``'s schedule."""
    from wrappers.solvers import solver_info

    return solver_info(solver).steps(len(policy.alphas_cumprod), steps)


def falcon_params(policy: Any, solver: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint's recommended Falcon parameters for ``solver``, with CLI overrides (not None) on top."""
    from wrappers import FalconConfig

    rec = (policy.recommended_falcon() or {}).get(solver, {})
    base = FalconConfig(**rec).to_dict()
    base.update({k: v for k, v in overrides.items() if v is not None})
    try:
        params = FalconConfig(**base).to_dict()
    except ValueError as e:  # FalconInputError: an out-of-range option
        raise typer.BadParameter(str(e)) from None
    k = len(policy.alphas_cumprod)
    if params["k_min"] >= k:
        raise typer.BadParameter(f"--k-min {params['k_min']} >= the schedule's {k} train steps: none would be scored")
    return params


def load_checked(env: str, ckpt: Path) -> Any:
    """Load ``ckpt`` and refuse one made for another env or observation type (a clear message, exit code 2)."""
    from checkpoints import CheckpointError

    try:
        return _load_checked(env, ckpt)
    except CheckpointError as e:
        console.print(f"[bold red]error:[/] {e}")
        raise typer.Exit(code=2) from e


def _load_checked(env: str, ckpt: Path) -> Any:
    from checkpoints import CheckpointError, load_policy

    task = get_task(env)
    policy = load_policy(ckpt)
    got_env, got_obs = policy.config.get("env"), policy.config.get("obs_type")
    if got_env != env or got_obs != task.obs_type:
        raise CheckpointError(
            f"{ckpt} was made for env {got_env!r} with {got_obs!r} observations, "
            f"but `falcon eval {env}` needs env {env!r} with {task.obs_type!r} observations"
        )
    if (policy.obs_dim, policy.action_dim) != (task.obs_dim, task.action_dim):
        raise CheckpointError(
            f"{ckpt} takes {policy.obs_dim}-dim observations and gives {policy.action_dim}-dim actions, "
            f"but {env} has {task.obs_dim}-dim observations and {task.action_dim}-dim actions"
        )
    return policy


IN_TRAINING = "in_training"
"""Where a checkpoint that has not reached its targets yet is kept (``checkpoints/ENV/in_training``): it is not the
env's default, and a later training stage continues it with ``falcon train ENV --init``."""


def checkpoint_for(env: str, ckpt: Path | None) -> Path:
    """``ckpt``, or the checkpoint bundled for ``env``; a clear error (exit 2) when there is none."""
    from checkpoints import bundled

    if ckpt is not None:
        return ckpt
    if not (bundled(env) / "config.json").exists():
        name = cli_name(env)
        dp = "" if env.startswith("metaworld/") else f", or a Diffusion Policy {env}_lowdim .ckpt"
        staged = bundled(env) / IN_TRAINING
        wip = f"; one still in training (see the model card) is at --ckpt {staged}" if staged.is_dir() else ""
        console.print(
            f"[bold red]error:[/] no checkpoint is bundled for {name} yet; pass --ckpt (ours{dp}), "
            f"or make one with `falcon collect {name}` and `falcon train {name}`{wip}"
        )
        raise typer.Exit(code=2)
    return bundled(env)


def bundled_envs() -> list[str]:
    """Envs whose bundled checkpoint exists (the fixed-name tasks, then the MetaWorld ones)."""
    from checkpoints import bundled

    from .registry import METAWORLD_TASKS, eval_envs

    names = [*eval_envs(), *(f"metaworld/{t}" for t in METAWORLD_TASKS)]
    return [env for env in names if (bundled(env) / "config.json").exists()]


RESULT_SCHEMA_VERSION = 1  # of `falcon eval --json` and the bench's JSON: bump when a field changes meaning


def strict_json(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None, so the file is standard JSON (no ``NaN``).

    >>> strict_json({"jsd": float("nan"), "ci": [0.1, float("inf")], "n": 3})
    {'jsd': None, 'ci': [0.1, None], 'n': 3}
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v) for v in obj]
    return obj


def write_json(path: Path, obj: Any, indent: int | None = None) -> None:
    """Write ``obj`` as standard JSON (non-finite floats as null)."""
    Path(path).write_text(json.dumps(strict_json(obj), indent=indent, allow_nan=False) + ("\n" if indent else ""))


def check_writable(path: Path, what: str = "output") -> None:
    """Refuse, before any work, an output path that cannot be written (a folder, a read-only file or folder): one
    line, exit code 2. Creates the missing parent folders.

    >>> try:
    ...     check_writable(Path("checkpoints"))
    ... except typer.BadParameter as e:
    ...     print(e)
    cannot write output checkpoints: it is a folder
    """
    path = Path(path)
    if path.is_dir():
        raise typer.BadParameter(f"cannot write {what} {path}: it is a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise typer.BadParameter(f"cannot write {what} {path}: {e.strerror}") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise typer.BadParameter(f"cannot write {what} {path}: it is read-only")
    if not os.access(path.parent, os.W_OK):
        raise typer.BadParameter(f"cannot write {what} {path}: its folder {path.parent} is not writable")


def check_action_steps(policy: Any, action_steps: int) -> int:
    """``action_steps`` if the policy's horizon can execute that many per chunk, else a clear --action-steps error."""
    from wrappers import FalconInputError, PolicySpec

    try:
        PolicySpec.of(policy, action_steps)
    except FalconInputError as e:
        raise typer.BadParameter(f"--action-steps {action_steps}: {e}") from None
    return action_steps


def slug(env: str) -> str:
    """File-name form of an env name (``metaworld/hammer-v3`` -> ``metaworld-hammer-v3``).

    >>> slug("metaworld/hammer-v3")
    'metaworld-hammer-v3'
    """
    return env.replace("/", "-")


def run_expert(episode_fn: Callable[[int], dict], seeds: list[int], workers: int, label: str) -> list[dict]:
    """Run ``episode_fn`` over ``seeds`` on ``workers`` processes with a progress bar (results in seed order)."""
    out: list[dict] = []
    with progress_bar() as bar:
        task = bar.add_task(label, total=len(seeds))
        if workers <= 1:
            for s in seeds:
                out.append(episode_fn(s))
                bar.advance(task)
        else:
            with worker_pool(workers) as pool:
                for r in pool.imap(episode_fn, seeds, chunksize=1):
                    out.append(r)
                    bar.advance(task)
    return out
