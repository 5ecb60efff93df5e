"""Benchmark environments re-created for Falcon (Gymnasium API), registered under ``falcon/``.

Each env module declares its benchmark task(s) as a ``TaskSpec`` (ids, dims, horizons, success and score rules,
expert, the paper's figures); this package registers the Gymnasium ids from them and ``task_spec(name)`` looks one
up. It knows nothing of policies; simulators (pymunk, robosuite, metaworld, gymnasium-robotics) are imported when
an env is made.

Example::

    >>> import envs
    >>> envs.task_spec("lift").obs_dim, envs.task_spec("metaworld/hammer-v3").env_id
    (19, 'falcon/MetaWorld-v0')
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from . import blockpush, kitchen, metaworld, pusht, robomimic
from .task_spec import PolicyObservation, TaskSpec

METAWORLD_PREFIX = "metaworld/"


def task_specs() -> dict[str, TaskSpec]:
    """Every task with a fixed name, by name (MetaWorld's are ``metaworld/TASK``: see ``task_spec``)."""
    return {
        pusht.TASK.name: pusht.TASK,
        blockpush.TASK.name: blockpush.TASK,
        **robomimic.TASKS,
        kitchen.TASK.name: kitchen.TASK,
    }


def task_spec(name: str) -> TaskSpec:
    """The task called ``name`` (``pusht``, ``lift``, ``metaworld/hammer-v3``, ...); KeyError if there is none.

    MetaWorld task names are not checked against metaworld here (that imports it): ``metaworld.task_names()`` does.
    """
    if name.startswith(METAWORLD_PREFIX):
        return metaworld.task_spec(name[len(METAWORLD_PREFIX) :])
    specs = task_specs()
    if name not in specs:
        raise KeyError(f"unknown task {name!r}; available: {', '.join(specs)}, metaworld/TASK")
    return specs[name]


def _register(spec: TaskSpec) -> None:
    if spec.env_id not in registry:
        register(
            id=spec.env_id,
            entry_point=spec.entry_point,
            kwargs=dict(spec.register_kwargs),
            max_episode_steps=spec.max_steps,
        )


for _spec in task_specs().values():
    _register(_spec)
_register(metaworld.task_spec(metaworld.BENCHMARK_TASKS[0]))  # one id for every MetaWorld task (kwarg ``task``)

__all__ = ["METAWORLD_PREFIX", "PolicyObservation", "TaskSpec", "task_spec", "task_specs"]
