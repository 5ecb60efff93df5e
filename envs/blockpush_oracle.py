"""BlockPush's scripted oracle (the original's MultimodalOrientedPushOracle, docs/envs.md 2.7).

It draws one of the four orders (which block first, into which target) from the env's RandomState right after
reset, pushes that block along the block->target line (re-orienting it first when its face is off by > 0.2 rad),
switches once the block is within 4 cm of its target, returns via its first pre-block point and the start,
then pushes the other block into the other target.
"""

from __future__ import annotations

import numpy as np

from .blockpush import CONTROL_HZ

ORDERS = [((0, 0), (1, 1)), ((0, 1), (1, 0)), ((1, 0), (0, 1)), ((1, 1), (0, 0))]  # (block, target) pairs


def _rotate(theta: float, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


class BlockPushOracle:
    """``act(obs) -> delta`` from the 16-dim observation; ``reset(rng)`` draws the order from the env's rng.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/BlockPush-v0"); obs, _ = env.reset(seed=0)
        >>> oracle = BlockPushOracle(); oracle.reset(env.unwrapped.rng)
        >>> delta = oracle.act(obs)
    """

    def __init__(self) -> None:
        self.order: tuple | None = None

    def reset(self, rng: np.random.RandomState) -> None:
        self.mode = int(rng.choice(4))  # an index into ORDERS, whose first pairs follow envs.blockpush.MODES
        self.order = ORDERS[self.mode]
        self.stage = 0
        self.phase = "move_to_pre_block"
        self.first_preblock: np.ndarray | None = None
        self.origin: np.ndarray | None = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        blocks = [obs[0:3], obs[3:6]]
        targets = [obs[10:12], obs[13:15]]
        ee = obs[8:10]
        if self.origin is None:
            self.origin = ee.copy()
        block_i, target_i = self.order[self.stage]
        if self.stage == 0 and np.linalg.norm(blocks[block_i][:2] - targets[target_i]) < 0.04:
            self.stage = 1
            self.phase = "return_to_first_preblock"
            block_i, target_i = self.order[1]
        xy_block, theta_block = blocks[block_i][:2], blocks[block_i][2]
        to_target = targets[target_i] - xy_block
        d = to_target / max(np.linalg.norm(to_target), 1e-9)
        theta_error = np.arctan2(d[1], d[0]) - theta_block
        while theta_error > np.pi / 4:
            theta_error -= np.pi / 2
        while theta_error < -np.pi / 4:
            theta_error += np.pi / 2
        pre_block, next_to, touching = xy_block - 0.05 * d, xy_block - 0.03 * d, xy_block - 0.01 * d
        to_ee = ee - xy_block
        dir_to_ee = to_ee / max(np.linalg.norm(to_ee), 1e-9)
        speed = 0.35
        delta = np.zeros(2)
        if self.phase == "move_to_pre_block":
            speed, delta = 0.3, pre_block - ee
            if np.linalg.norm(delta) < 0.001:
                self.phase = "move_to_block"
                if self.first_preblock is None:
                    self.first_preblock = pre_block.copy()
        if self.phase == "return_to_first_preblock":
            goal = self.first_preblock if self.first_preblock is not None else np.zeros(2)
            speed, delta = 0.3, goal - ee
            if np.linalg.norm(delta) < 0.001:
                self.phase = "return_to_origin"
        if self.phase == "return_to_origin":
            speed, delta = 0.3, self.origin - ee
            if np.linalg.norm(delta) < 0.001:
                self.phase = "move_to_pre_block"
        if self.phase == "move_to_block":
            delta = next_to - ee
            if np.linalg.norm(delta) < 0.001:
                self.phase = "push_block"
            if theta_error > 0.2:
                self.phase = "orient_block_left"
            if theta_error < -0.2:
                self.phase = "orient_block_right"
        if self.phase == "push_block":
            delta = touching - ee
            if abs(theta_error) > 0.2:
                self.phase = "move_to_pre_block"
        if self.phase in ("orient_block_left", "orient_block_right"):
            speed = 0.15
            sign = 1.0 if self.phase == "orient_block_left" else -1.0
            spot = xy_block + _rotate(sign * 0.2, dir_to_ee) * 0.025
            delta = spot - ee
            if (sign > 0 and theta_error < 0.03) or (sign < 0 and theta_error > -0.03):
                self.phase = "move_to_pre_block"
        cap = speed / CONTROL_HZ
        length = np.linalg.norm(delta)
        if length > cap:
            delta = delta / length * cap
        return delta.astype(np.float32)


def oracle_episode(seed: int, max_steps: int = 350, noise: float = 0.0, noise_prob: float = 0.3) -> dict:
    """One oracle episode from reset seed ``seed``: per-step obs and actions, outcome and mode.

    With ``noise`` > 0 the executed action is perturbed (DART-style, Laskey et al. 2017): on a random
    ``noise_prob`` of the steps a Gaussian of std ``noise`` metres is added to the delta, while the *recorded* action
    stays the oracle's clean one. The demos then visit the off-nominal states (a block turned off the push line, an
    effector beside it) that a learned policy's own small errors lead to, with the oracle's correction as the label.
    """
    from .blockpush import BlockPushEnv

    env = BlockPushEnv()
    obs, info = env.reset(seed=seed)
    oracle = BlockPushOracle()
    oracle.reset(env.rng)
    perturb = np.random.default_rng([seed, 7])  # its own stream: the env's rng stays as in the clean episode
    observations, actions, rewards = [], [], []
    for _ in range(max_steps):
        observations.append(obs)
        action = oracle.act(obs)
        actions.append(action)
        executed = action
        if noise > 0 and perturb.random() < noise_prob:
            executed = (action + perturb.normal(0.0, noise, 2)).astype(np.float32)
        obs, reward, terminated, _, info = env.step(executed)
        rewards.append(reward)
        if terminated:
            break
    total = float(sum(set(rewards)))
    return {
        "seed": seed,
        "obs": np.asarray(observations, np.float32),
        "action": np.asarray(actions, np.float32),
        "success": total > 0.9,
        "p1": total > 0.4,
        "total_reward": total,
        "steps": len(actions),
        "mode": oracle.mode,
        "entries": info["entries"],
        "max_reward": total,
        "final_reward": rewards[-1],
    }
