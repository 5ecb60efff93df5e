"""BlockPush (multimodal): a cylindrical effector pushes two blocks into two targets, in 2D with pymunk.

Re-created from the original PyBullet task (docs/envs.md section 2) in its units (metres): workspace
x in [0.15, 0.70], y in [-0.5, 0.5]; 4 cm cubes; 12 cm target squares; 5 cm tolerance; 10 Hz control; 2-dim
delta-xy actions added to the effector target (absolute as an option); the same 16-dim observation; reward 0.49
for each first (block, target) entry and 0.51 when both blocks sit in different targets (done); 350 steps.
The blocks are quasi-static (zero damping, as the original's blocks measured), the effector follows its target.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .task_spec import TaskSpec

MM = 1000.0  # pymunk works in millimetres (its collision slop is 0.1 units); the interface is in metres
X_RANGE, Y_RANGE = (0.15, 0.70), (-0.50, 0.50)
MAX_DELTA = 0.1  # relative actions: the largest effector move per step and axis (m), the action box
BLOCK_HALF = 0.02
EFFECTOR_RADIUS = 0.0055
TARGET_HALF = 0.06
GOAL_TOLERANCE = 0.05
CONTROL_HZ, SUBSTEPS = 10, 24
EFFECTOR_START = np.array([0.30, -0.40])
EVENT_KEYS = ("REACH_0", "REACH_1", "TARGET_0_0", "TARGET_0_1", "TARGET_1_0", "TARGET_1_1")


class BlockPushSim:
    """The pymunk world: two dynamic blocks and a kinematic disc effector that reaches its target each step."""

    def __init__(self) -> None:
        import pymunk  # the ``pusht`` extra; imported when a world is made, not with ``envs``

        self.space = pymunk.Space()
        self.space.gravity = (0, 0)
        self.space.damping = 0.0
        self.effector = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(self.effector, pymunk.Circle(self.effector, EFFECTOR_RADIUS * MM))
        self.blocks = []
        side = 2 * BLOCK_HALF * MM
        for _ in range(2):
            body = pymunk.Body(0.01, pymunk.moment_for_box(0.01, (side, side)))
            shape = pymunk.Poly.create_box(body, (side, side))
            shape.friction = 0.5
            self.space.add(body, shape)
            self.blocks.append(body)

    def set_state(self, effector: np.ndarray, blocks: list[np.ndarray]) -> None:
        self.effector.position = tuple(effector * MM)
        self.effector.velocity = (0, 0)
        for body, pose in zip(self.blocks, blocks, strict=True):
            body.angle = float(pose[2])
            body.position = tuple(pose[:2] * MM)
            body.velocity, body.angular_velocity = (0, 0), 0

    def step(self, target: np.ndarray) -> None:
        """Move the effector to ``target`` (metres) over one control step of 24 substeps."""
        dt = 1.0 / (CONTROL_HZ * SUBSTEPS)
        start = np.array(self.effector.position)
        velocity = (target * MM - start) * CONTROL_HZ
        self.effector.velocity = tuple(velocity)
        for _ in range(SUBSTEPS):
            self.space.step(dt)
        self.effector.velocity = (0, 0)
        self.effector.position = tuple(target * MM)

    @property
    def effector_xy(self) -> np.ndarray:
        return np.array(self.effector.position) / MM

    def block_pose(self, i: int) -> np.ndarray:
        b = self.blocks[i]
        return np.array([b.position[0] / MM, b.position[1] / MM, b.angle])


class BlockPushEnv(gym.Env):
    """Gymnasium BlockPush multimodal: push both blocks into the two targets, in any order.

    Observation (16, float32): block xy, block yaw mod pi, block2 xy, yaw2, effector xy, effector target xy,
    target xy, target yaw mod pi, target2 xy, target2 yaw. ``info`` carries the events (``REACH_i``,
    ``TARGET_{block}_{target}``: step of first occurrence or -1) and ``entries``, the (block, target) entries
    in order.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/BlockPush-v0")
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape
        (16,)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, abs_action: bool = False, render_mode: str | None = None, render_size: int = 256) -> None:
        self.abs_action, self.render_mode, self.render_size = abs_action, render_mode, render_size
        if abs_action:
            self.action_space = spaces.Box(
                np.array([X_RANGE[0], Y_RANGE[0]]), np.array([X_RANGE[1], Y_RANGE[1]]), dtype=np.float32
            )
        else:
            self.action_space = spaces.Box(-MAX_DELTA, MAX_DELTA, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(16,), dtype=np.float32)
        self._rs: np.random.RandomState | None = None
        self.sim = BlockPushSim()

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._rs is None:
            self._rs = np.random.RandomState(seed if seed is not None else int(self.np_random.integers(2**31)))
        rs = self._rs
        x1, y1 = 0.4 + rs.uniform(-0.1, 0.1), -0.2 + rs.uniform(-0.15, 0.15)
        yaw1 = rs.uniform(np.pi)  # low=pi, high=1: yaw in (1, pi], as the original
        for _ in range(1000):
            x2, y2 = 0.4 + rs.uniform(-0.1, 0.1), -0.2 + rs.uniform(-0.15, 0.15)
            if abs(x2 - x1) > 0.1:
                break
        yaw2 = rs.uniform(np.pi)
        add = 0.12 * rs.choice([-1, 1])
        tx1, ty1 = 0.4 + add + rs.uniform(-0.005, 0.005), 0.2 + rs.uniform(-0.0075, 0.0075)
        tyaw1 = np.pi + rs.uniform(-np.pi / 30, np.pi / 30)
        for _ in range(1000):
            tx2, ty2 = 0.4 - add + rs.uniform(-0.005, 0.005), 0.2 + rs.uniform(-0.0075, 0.0075)
            if abs(tx2 - tx1) > 0.12:
                break
        tyaw2 = np.pi + rs.uniform(-np.pi / 30, np.pi / 30)
        self.targets = np.array([[tx1, ty1, tyaw1], [tx2, ty2, tyaw2]])
        self.sim = BlockPushSim()
        self.sim.set_state(EFFECTOR_START.copy(), [np.array([x1, y1, yaw1]), np.array([x2, y2, yaw2])])
        self.effector_target = EFFECTOR_START.copy()
        self._start_norms = [np.linalg.norm(self.sim.block_pose(i)[:2]) for i in range(2)]
        self.events = dict.fromkeys(EVENT_KEYS, -1)
        self.entries: list[tuple[int, int]] = []
        self._step_count = 0
        self._tick()
        return self._obs(), self._info()

    @property
    def rng(self) -> np.random.RandomState:
        """The env's RandomState (the original oracle draws its order from it right after reset)."""
        return self._rs

    # ------------------------------------------------------------------ step
    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,) or not np.isfinite(action).all():
            raise ValueError(f"BlockPush action must be a finite [dx, dy] (or [x, y] with abs_action), got {action!r}")
        # a relative action is clipped to its declared box (one step moves the effector at most 0.1 m per axis)
        target = action if self.abs_action else self.effector_target + np.clip(action, -MAX_DELTA, MAX_DELTA)
        target = np.array([np.clip(target[0], *X_RANGE), np.clip(target[1], *Y_RANGE)])
        self.effector_target = target
        self.sim.step(target)
        self._tick()
        reward = self._reward()
        return self._obs(), reward, reward >= 0.5, False, self._info()

    def _tick(self) -> None:
        self._step_count += 1
        for i in range(2):
            key = f"REACH_{i}"
            if self.events[key] < 0 and abs(np.linalg.norm(self.sim.block_pose(i)[:2]) - self._start_norms[i]) > 1e-3:
                self.events[key] = self._step_count

    def _reward(self) -> float:
        reward = 0.0
        blocks = [self.sim.block_pose(i)[:2] for i in range(2)]
        for t in range(2):
            for b in range(2):
                key = f"TARGET_{b}_{t}"
                if self.events[key] < 0 and np.linalg.norm(blocks[b] - self.targets[t, :2]) < GOAL_TOLERANCE:
                    self.events[key] = self._step_count
                    self.entries.append((b, t))
                    reward += 0.49
        closest = [
            int(np.argmin([np.linalg.norm(blocks[b] - self.targets[t, :2]) for t in range(2)])) for b in range(2)
        ]
        inside = all(np.linalg.norm(blocks[b] - self.targets[closest[b], :2]) < GOAL_TOLERANCE for b in range(2))
        if inside and closest[0] != closest[1]:
            reward = 0.51
        return reward

    def _obs(self) -> np.ndarray:
        b1, b2 = self.sim.block_pose(0), self.sim.block_pose(1)
        return np.array(
            [
                *b1[:2],
                b1[2] % np.pi,
                *b2[:2],
                b2[2] % np.pi,
                *self.sim.effector_xy,
                *self.effector_target,
                *self.targets[0, :2],
                self.targets[0, 2] % np.pi,
                *self.targets[1, :2],
                self.targets[1, 2] % np.pi,
            ],
            dtype=np.float32,
        )

    def _info(self) -> dict:
        blocks = [self.sim.block_pose(i) for i in range(2)]
        in_target = [
            [bool(np.linalg.norm(blocks[b][:2] - self.targets[t, :2]) < GOAL_TOLERANCE) for t in range(2)]
            for b in range(2)
        ]
        both = any(in_target[0][t] and in_target[1][1 - t] for t in range(2))
        return {
            **self.events,
            "entries": list(self.entries),
            "is_success": both,
            "block_poses": np.array(blocks),
            "targets": self.targets.copy(),
            "effector": self.sim.effector_xy,
        }

    # ------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        import cv2

        size = self.render_size
        img = np.full((size, size, 3), 255, dtype=np.uint8)

        def px(xy: np.ndarray) -> np.ndarray:  # world x right -> image y down; y -> image x
            u = (xy[..., 1] - Y_RANGE[0]) / (Y_RANGE[1] - Y_RANGE[0])
            v = 1 - (xy[..., 0] - (X_RANGE[0] - 0.1)) / (X_RANGE[1] - X_RANGE[0] + 0.2)
            return np.stack([u, v], -1) * size

        def square(center: np.ndarray, half: float) -> np.ndarray:
            c, s = np.cos(center[2]), np.sin(center[2])
            corners = (
                np.array([[-half, -half], [half, -half], [half, half], [-half, half]]) @ np.array([[c, -s], [s, c]]).T
                + center[:2]
            )
            return np.round(px(corners)).astype(np.int32)

        for t, colour in zip(self.targets, [(90, 200, 90), (220, 90, 90)], strict=True):
            cv2.polylines(img, [square(t, TARGET_HALF)], True, colour, 2)
        for i, colour in enumerate([(255, 87, 89), (87, 255, 89)]):
            cv2.fillPoly(img, [square(self.sim.block_pose(i), BLOCK_HALF)], colour)
        e = np.round(px(self.sim.effector_xy)).astype(int)
        cv2.circle(img, (int(e[0]), int(e[1])), max(2, int(EFFECTOR_RADIUS / 1.0 * size)), (40, 40, 40), -1)
        return img


def unique_reward_sum(rewards: list[float]) -> float:
    """BlockPush's score: the sum of the distinct step rewards (0, 0.49, 0.51 or 1.0).

    >>> unique_reward_sum([0.0, 0.49, 0.49, 0.51])
    1.0
    """
    return float(sum(set(rewards)))


MODES = ("1-1", "1-2", "2-1", "2-2")  # which block entered which target first ("1-2": block 1 into target 2)


def mode_label(block: int, target: int) -> str:
    """The mode name of a first entry of ``block`` into ``target`` (0-based): ``mode_label(0, 1) == "1-2"``."""
    return f"{block + 1}-{target + 1}"


def first_entry_mode(info: dict) -> str | None:
    """The mode of an episode from its ``entries`` (env info or expert episode): the first block-target entry.

    >>> first_entry_mode({"entries": [(1, 0), (0, 1)]}), first_entry_mode({"entries": []})
    ('2-1', None)
    """
    entries = info.get("entries")
    if entries is None or len(entries) == 0:
        return None
    return mode_label(int(entries[0][0]), int(entries[0][1]))


def blockpush_outcome(rewards: list[float], info: dict) -> dict:
    """p1 / p2 and the mode: which block entered which target first (``"1-2"``: block 1 into target 2)."""
    total = unique_reward_sum(rewards)
    entries = [tuple(int(v) for v in e) for e in info.get("entries", [])]
    return {"p1": total > 0.4, "p2": total > 0.9, "mode": first_entry_mode(info), "entries": entries}


TASK = TaskSpec(
    name="blockpush",
    env_id="falcon/BlockPush-v0",
    entry_point="envs.blockpush:BlockPushEnv",
    obs_dim=16,
    action_dim=2,
    max_steps=350,
    success_rule="p2: both blocks in a target (score, the sum of the distinct rewards, > 0.9); p1: one (> 0.4)",
    expert="envs.blockpush_oracle:oracle_episode",
    expert_name="BlockPushOracle (multimodal oriented push)",
    obs_from_data=lambda d: d["obs"],
    abs_from_data=lambda d: d["obs"][:, 8:10] + d["action"],  # effector target + delta
    score=unique_reward_sum,
    outcome=blockpush_outcome,
    modes=MODES,
    mode_of=first_entry_mode,
    success_name="p2",
    dp_tasks=("blockpush_lowdim_seed", "blockpush_lowdim_seed_abs"),
    # the paper's Tables 11-12 (DDPM only)
    paper={"ddpm": {"steps": 100, "speedup": 2.8, "success": 0.97, "plain_success": 0.94}},
)
