"""The CLI's view of the benchmark tasks: a lookup over the ``TaskSpec`` each env module declares (``envs``).

Nothing about a task is typed here: dims, horizons, experts, score rules and the paper's figures live beside the
env. This module adds only what is the CLI's own: how a user names a task (``metaworld --task T``), the seed
ranges, and errors worded for the command line.
"""

from __future__ import annotations

import typer

import envs as _envs

if not hasattr(_envs, "task_specs"):  # another `envs` (PyPI's, or a folder of the user's) shadows ours
    raise ImportError(
        f"'import envs' found {getattr(_envs, '__file__', None) or _envs!r}, not Falcon's envs package: "
        "uninstall the other one (pip uninstall envs) or run from a folder that does not hold an envs/ of its own"
    )

from envs import METAWORLD_PREFIX, TaskSpec, task_spec, task_specs  # noqa: E402
from envs.metaworld import BENCHMARK_TASKS as METAWORLD_TASKS

TEST_SEED_START = 100_000  # reported once (Diffusion Policy's test seeds)
VALIDATION_SEED_START = 200_000  # parameters are chosen on these

__all__ = [
    "METAWORLD_TASKS",
    "TEST_SEED_START",
    "VALIDATION_SEED_START",
    "TaskSpec",
    "cli_name",
    "env_name",
    "envs_help",
    "eval_envs",
    "get_task",
]


def eval_envs() -> list[str]:
    """Tasks with a fixed name, each a `falcon eval ENV` command (MetaWorld has `falcon eval metaworld --task T`)."""
    return list(task_specs())


def expert_envs() -> list[str]:
    """Tasks with a scripted expert (fixed names; every bundled MetaWorld task has one too)."""
    return [name for name, spec in task_specs().items() if spec.has_expert]


def envs_help(with_expert: bool = False) -> str:
    """The env names a command takes, for its help text, e.g. ``pusht, blockpush, lift, can, square, metaworld``."""
    names = expert_envs() if with_expert else eval_envs()
    return ", ".join([*names, "metaworld"])


def env_name(env: str, task: str | None) -> str:
    """The env key the CLI works with: ``metaworld`` + ``--task T`` becomes ``metaworld/T``."""
    if env == "metaworld":
        if not task:
            raise typer.BadParameter(f"metaworld needs --task, e.g. --task {METAWORLD_TASKS[0]}")
        return f"{METAWORLD_PREFIX}{task}"
    if task:
        raise typer.BadParameter(f"--task is for metaworld only, not {env}")
    return env


def cli_name(env: str) -> str:
    """How a user names ``env`` on the command line (``metaworld/T`` is ``metaworld --task T``)."""
    return env.replace(METAWORLD_PREFIX, "metaworld --task ", 1)


def get_task(name: str, need_expert: bool = False) -> TaskSpec:
    """The env's task spec; with ``need_expert``, refuse envs that have no scripted expert (a usage error)."""
    if name.startswith(METAWORLD_PREFIX):
        from envs.metaworld import task_names

        mw = name[len(METAWORLD_PREFIX) :]
        if mw not in task_names():
            raise typer.BadParameter(f"unknown MetaWorld task {mw!r}; e.g. {', '.join(METAWORLD_TASKS)}")
        return task_spec(name)
    if name not in task_specs():
        raise typer.BadParameter(f"unknown env {name!r}; available: {', '.join(eval_envs())}, metaworld --task T")
    task = task_spec(name)
    if need_expert and not task.has_expert:
        raise typer.BadParameter(f"{name} has no scripted expert; envs with one: {', '.join(expert_envs())}")
    return task
