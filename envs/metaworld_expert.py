"""MetaWorld v3 demos from metaworld's own scripted policies (``metaworld.policies.ENV_POLICY_MAP``).

Each shipped policy reads metaworld's float64 observation (hand, gripper, object and goal positions) and returns
a proportional hand move plus a gripper effort; its moves can exceed the action range, so they are clipped to
[-1, 1] (the env would clip them anyway) and the clipped action is what gets recorded.
"""

from __future__ import annotations

import warnings

import numpy as np

from envs.demo_recorder import record_demo
from envs.metaworld import BENCHMARK_TASKS, MAX_STEPS, MetaWorldEnv, quiet_metaworld

EXPERT_TASKS = BENCHMARK_TASKS  # the tasks whose scripted policies this project records demos from


def scripted_policy(task: str):
    """metaworld's scripted policy for ``task`` (any v3 name in ``ENV_POLICY_MAP``), with ``get_action(raw_obs)``."""
    with quiet_metaworld():
        from metaworld.policies import ENV_POLICY_MAP
    if task not in ENV_POLICY_MAP:
        raise ValueError(f"no scripted MetaWorld policy for {task!r}; available: v3 names such as {EXPERT_TASKS}")
    return ENV_POLICY_MAP[task]()


def expert_episode(task: str, seed: int, max_steps: int | None = None, extra_steps: int = 10) -> dict:
    """Run metaworld's scripted policy for one episode of ``task`` from reset seed ``seed``; return its records.

    The episode ends ``extra_steps`` after the first success (short demos) or at ``max_steps`` (default: the
    env's 500). Records, one row per env step with the observation before the action: ``obs`` [T, 39] and
    ``action`` [T, 4] (float32, actions clipped to [-1, 1]); outcome: ``success``, ``max_reward``,
    ``final_reward``, ``steps``, ``first_success`` (step count when success first held, or -1).

    Example::

        >>> ep = expert_episode("button-press-v3", 100000)
        >>> ep["success"], ep["obs"].shape[1], ep["action"].shape[1]
        (True, 39, 4)
    """
    policy = scripted_policy(task)
    max_steps = MAX_STEPS if max_steps is None else max_steps
    env = MetaWorldEnv(task, terminate_on_success=False, max_steps=max_steps)  # step on after success
    try:
        obs, _ = env.reset(seed=seed)
        with warnings.catch_warnings():  # policies warn whenever a move exceeds [-1, 1]; clipping is intended
            warnings.filterwarnings("ignore", message="Constant")
            return record_demo(
                env, obs, lambda: np.clip(policy.get_action(env.raw_obs), -1.0, 1.0), seed, max_steps, extra_steps
            )
    finally:
        env.close()
