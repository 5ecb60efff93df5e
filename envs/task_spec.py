"""What a benchmark task is, declared once beside its env: ids, dims, horizons, success and score rules, expert,
demo layout and the paper's figures.

Each env module declares the ``TaskSpec`` of its task(s) (``envs.pusht.TASK``, ``envs.robomimic.TASKS``, ...);
``envs`` registers the Gymnasium ids from them and the CLI looks them up (``envs.task_specs()``). Adding an env means
one env module with its spec (and its expert). Nothing here imports a simulator; ``TaskSpec.make_env`` makes the
env with its observations as the task's policies take them (``PolicyObservation``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType
from typing import Any

import gymnasium as gym
import numpy as np


def max_reward(rewards: list[float]) -> float:
    """Diffusion Policy's runner score: the largest step reward of the episode.

    >>> max_reward([0.0, 0.4, 1.0, 0.2])
    1.0
    """
    return float(max(rewards))


def demo_obs(data: Mapping[str, np.ndarray]) -> np.ndarray:
    """The policy observation of a demo whose zarr ``obs`` array already is it."""
    return data["obs"]


def same_obs(obs: np.ndarray) -> np.ndarray:
    """An env whose observation is the policy observation as it is."""
    return obs


def _frozen(d: Mapping | None = None) -> Mapping:
    return MappingProxyType(dict(d or {}))


@dataclass(frozen=True)
class TaskSpec:
    """One benchmark task: everything the CLI, the loaders and the reports need to know about it.

    Args:
        name: the CLI's name (``pusht``, ``lift``, ``metaworld/hammer-v3``): checkpoints, demos and results use it.
        env_id: the Gymnasium id (registered by ``envs``).
        entry_point: ``module:Class`` of the env.
        obs_dim: policy observation size (what the env's ``obs_from_env`` returns).
        action_dim: action size.
        max_steps: episode horizon, Diffusion Policy's runner ``max_steps`` for the task (the paper's protocol).
        success_rule: in words, when an episode counts as a success (``success_name`` names the measure).
        env_kwargs: keyword arguments ``falcon eval`` passes to ``gymnasium.make`` (e.g. end at success).
        paper_env_kwargs: what ``--protocol paper`` changes in ``env_kwargs`` so the env runs as in the paper's
            runner (e.g. not ending at success, as robomimic's envs never do); empty where the runner's env itself
            ends the episode (PushT and BlockPush are done at success in Diffusion Policy too).
        register_kwargs: keyword arguments registered with the id (fixed per id, e.g. the RoboMimic task).
        obs_type: the observation type a checkpoint for this task must have been trained on.
        expert: ``module:function`` of the scripted expert's episode function ``f(*expert_args, seed, ...)``
            (None: no expert); imported only when used.
        expert_args: positional arguments bound before the seed (e.g. the RoboMimic task name).
        expert_name: the expert as the demo files and reports name it.
        data_keys: the zarr arrays a demo file holds (Diffusion Policy's layout).
        obs_from_data: demo arrays -> policy observations [N, obs_dim].
        obs_from_env: env observation -> policy observation.
        abs_from_data: demo arrays -> absolute actions, for ``falcon train --abs-action`` (None: not offered).
        score: step rewards -> episode score.
        outcome: (step rewards, last info) -> extra per-episode fields (``p1``, ``mode``, ...), or None. The
            rewards as ``falcon eval`` keeps them: ``rewards[0]`` = 0 before the first step, ``rewards[i]`` that of
            step i.
        modes: mode labels for the multimodality report (empty: none).
        mode_of: an episode's mode label from its info (or an expert episode's record), or None.
        success_name: the per-episode field that is the success measure (``success``, or ``p2`` for BlockPush).
        dp_tasks: Diffusion Policy task names whose checkpoints are for this task.
        paper: the paper's figures per base solver: ``{solver: {"steps": N, "speedup": x, ...}}``.

    Example::

        >>> spec = TaskSpec("toy", "falcon/Toy-v0", "toy:Env", obs_dim=3, action_dim=1, max_steps=50,
        ...                 success_rule="reward 1")
        >>> spec.has_expert, spec.score([0.0, 1.0])
        (False, 1.0)
    """

    name: str
    env_id: str
    entry_point: str
    obs_dim: int
    action_dim: int
    max_steps: int
    success_rule: str
    env_kwargs: Mapping[str, Any] = field(default_factory=_frozen)
    paper_env_kwargs: Mapping[str, Any] = field(default_factory=_frozen)
    register_kwargs: Mapping[str, Any] = field(default_factory=_frozen)
    obs_type: str = "state"
    expert: str | None = None
    expert_args: tuple = ()
    expert_name: str = ""
    data_keys: tuple[str, ...] = ("obs", "action")
    obs_from_data: Callable[[Mapping[str, np.ndarray]], np.ndarray] = demo_obs
    obs_from_env: Callable[[np.ndarray], np.ndarray] = same_obs
    abs_from_data: Callable[[Mapping[str, np.ndarray]], np.ndarray] | None = None
    score: Callable[[list[float]], float] = max_reward
    outcome: Callable[[list[float], dict], dict] | None = None
    modes: tuple[str, ...] = ()
    mode_of: Callable[[Mapping[str, Any]], str | None] | None = None
    success_name: str = "success"
    dp_tasks: tuple[str, ...] = ()
    paper: Mapping[str, Mapping[str, Any]] = field(default_factory=_frozen)

    def __post_init__(self) -> None:
        for name in ("env_kwargs", "paper_env_kwargs", "register_kwargs", "paper"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def has_expert(self) -> bool:
        """Whether a scripted expert exists (``falcon expert`` / ``falcon collect``)."""
        return self.expert is not None

    @property
    def expert_episode(self) -> Callable[..., dict]:
        """The expert's episode function with ``expert_args`` bound: ``f(seed, ...) -> episode dict`` (picklable)."""
        if self.expert is None:
            raise LookupError(f"{self.name} has no scripted expert")
        module, _, func = self.expert.partition(":")
        fn = getattr(importlib.import_module(module), func)
        return partial(fn, *self.expert_args) if self.expert_args else fn

    def paper_figure(self, solver: str, steps: int) -> Mapping[str, Any]:
        """The paper's figures for ``solver`` when it used ``steps`` steps (empty if the paper has none).

        >>> TaskSpec("t", "i", "m:C", 1, 1, 10, "-", paper={"ddpm": {"steps": 100, "speedup": 2.8}}).paper_figure(
        ...     "ddpm", 100)["speedup"]
        2.8
        """
        fig = self.paper.get(solver, {})
        return fig if fig.get("steps") == steps else {}

    def make_env(self, protocol: str = "success", **kwargs: Any) -> gym.Env:
        """The task's env as ``falcon eval`` makes it, its observations already the policy's (``PolicyObservation``).

        Args:
            protocol: ``success`` (the episode ends at success, ``env_kwargs``) or ``paper`` (Diffusion Policy's
                runner: ``paper_env_kwargs`` on top, the full horizon).
            kwargs: more ``gymnasium.make`` keyword arguments (``render_mode``, ``abs_action``, ...).

        >>> import envs
        >>> env = envs.task_spec("pusht").make_env()
        >>> obs, info = env.reset(seed=100000)
        >>> obs.shape, env.observation_space.shape
        ((20,), (20,))
        """
        if protocol not in ("success", "paper"):
            raise ValueError(f"protocol must be 'success' or 'paper', got {protocol!r}")
        paper = self.paper_env_kwargs if protocol == "paper" else {}
        return PolicyObservation(gym.make(self.env_id, **{**self.env_kwargs, **paper, **kwargs}), self)


class PolicyObservation(gym.ObservationWrapper):
    """An env's observations as the task's policies take them (``TaskSpec.obs_from_env``): e.g. PushT's 40-dim
    keypoint observation (keypoints, agent, visibility mask) becomes the 20 dims Diffusion Policy's keypoint policies
    were trained on. Envs whose observation already is the policy's pass through unchanged.

    Args:
        env: an env of the task (``gymnasium.make(task.env_id, ...)``).
        task: the task whose policies will act on the observations.

    >>> import envs
    >>> env = PolicyObservation(gym.make("falcon/PushT-v0", obs_type="keypoints"), envs.task_spec("pusht"))
    >>> env.reset(seed=100000)[0].shape
    (20,)
    >>> PolicyObservation(gym.make("falcon/PushT-v0"), envs.task_spec("pusht"))
    Traceback (most recent call last):
    ...
    ValueError: pusht policies take 20-dim observations (obs_type 'keypoints'); this env's (5,) observations give (5,)
    """

    def __init__(self, env: gym.Env, task: TaskSpec) -> None:
        super().__init__(env)
        shape = env.observation_space.shape
        given = np.shape(task.obs_from_env(np.zeros(shape, np.float32))) if shape is not None else None
        if given != (task.obs_dim,):
            raise ValueError(
                f"{task.name} policies take {task.obs_dim}-dim observations (obs_type {task.obs_type!r}); "
                f"this env's {shape} observations give {given}"
            )
        self.task = task
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (task.obs_dim,), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The policy observation of one env observation."""
        return self.task.obs_from_env(observation)
