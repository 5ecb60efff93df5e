"""The episode loop every scripted expert shares: act, step, record, and stop a few steps after success."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np


class Perturbed(gym.ActionWrapper):
    """DART-style perturbation (Laskey et al. 2017): on a random ``prob`` of the steps a Gaussian of std ``std``
    (action units) is added to the action the env executes, clipped to [-1, 1]; the demo records the expert's clean
    one. An expert that reads the state every step then corrects, so the demos show recoveries from the states a
    policy's own errors lead to (covariate shift), not only the expert's one path.

    Args:
        env: the env whose executed actions are perturbed (actions in [-1, 1]).
        std: the noise's standard deviation, in action units.
        prob: the fraction of steps perturbed (each step drawn independently).
        seed: seeds the wrapper's own random stream, so the env's own stream stays as in the clean episode.
        active: called each step; the step may be perturbed only when it returns True (to perturb one phase of
            an expert's task, say; settable after construction, when the expert exists). None: every step may be.

    Example::

        >>> env = Perturbed(gym.make("MountainCarContinuous-v0"), std=0.5, prob=1.0, seed=0)
        >>> env.action(np.zeros(1)).round(3)
        array([0.374], dtype=float32)
        >>> env.active = lambda: False
        >>> env.action(np.zeros(1))
        array([0.], dtype=float32)
    """

    def __init__(
        self, env: gym.Env, std: float, prob: float, seed: int, active: Callable[[], bool] | None = None
    ) -> None:
        super().__init__(env)
        if std < 0 or not 0 <= prob <= 1:
            raise ValueError(f"Perturbed needs std >= 0 and 0 <= prob <= 1, got std={std!r}, prob={prob!r}")
        self.std, self.prob, self.active = std, prob, active
        self.rng = np.random.default_rng([seed, 7])

    def action(self, action: np.ndarray) -> np.ndarray:
        if self.rng.random() < self.prob and (self.active is None or self.active()):
            action = np.clip(action + self.rng.normal(0.0, self.std, np.shape(action)), -1.0, 1.0)
        return np.asarray(action, dtype=np.float32)


def record_demo(
    env: gym.Env, obs: np.ndarray, act: Callable[[], np.ndarray], seed: int, max_steps: int, extra_steps: int
) -> dict:
    """Run ``act`` (the expert's next action, read from the env's state) from the reset observation ``obs``.

    The episode ends ``extra_steps`` after the first success (short demos) or at ``max_steps``. Records, one row
    per env step with the observation before the action: ``obs`` [T, D] and ``action`` [T, D_a] (float32);
    outcome: ``success``, ``max_reward``, ``final_reward``, ``steps``, ``first_success`` (step count when success
    first held, or -1).

    Example::

        >>> from envs.robomimic import RoboMimicEnv
        >>> from envs.robomimic_expert import LiftExpert
        >>> env = RoboMimicEnv("lift"); obs, _ = env.reset(seed=0)
        >>> ep = record_demo(env, obs, LiftExpert(env).act, seed=0, max_steps=400, extra_steps=10)
    """
    observations, actions, rewards = [], [], [0.0]
    first_success = -1
    for t in range(max_steps):
        observations.append(obs)
        action = act()
        actions.append(action)
        obs, reward, _, _, info = env.step(action)
        rewards.append(float(reward))
        if info["is_success"] and first_success < 0:
            first_success = t + 1
        if first_success >= 0 and t + 1 >= first_success + extra_steps:
            break
    return {
        "seed": seed,
        "obs": np.asarray(observations, dtype=np.float32).reshape(len(observations), -1),
        "action": np.asarray(actions, dtype=np.float32).reshape(len(actions), -1),
        "success": first_success >= 0,
        "max_reward": float(max(rewards)),
        "final_reward": float(rewards[-1]),
        "steps": len(actions),
        "first_success": first_success,
    }
