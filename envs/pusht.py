"""PushT on pymunk 7 or 6 (Diffusion Policy's physics), faithful to Diffusion Policy's env (docs/envs.md section 1).

A kinematic disc agent pushes a T-shaped block onto a fixed goal pose. 10 Hz control, 10 PD substeps at
100 Hz, zero space damping (the block is quasi-static), shapely coverage, reward ``clip(coverage / 0.95, 0, 1)``,
success and termination when coverage > 0.95. Reset draws follow Diffusion Policy's ``RandomState(seed)``
sequence and legacy set-state order, so seed 100000 gives the same start as their test runner.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .task_spec import TaskSpec

if TYPE_CHECKING:  # pymunk and shapely (the ``pusht`` extra) are imported when a world or a coverage is made
    import pymunk
    from shapely.geometry import MultiPolygon

WINDOW = 512
SIM_HZ, CONTROL_HZ = 100, 10
K_P, K_V = 100.0, 20.0
AGENT_RADIUS = 15.0
GOAL_POSE = np.array([256.0, 256.0, np.pi / 4])
SUCCESS_COVERAGE = 0.95
OBS_MARGIN = 64.0
BAR = [(-60.0, 0.0), (60.0, 0.0), (60.0, 30.0), (-60.0, 30.0)]
STEM = [(-15.0, 30.0), (15.0, 30.0), (15.0, 120.0), (-15.0, 120.0)]
WALLS = [((5, 506), (5, 5)), ((5, 5), (506, 5)), ((506, 5), (506, 506)), ((5, 506), (506, 506))]
BLOCK_KEYPOINTS = np.array(
    json.loads((Path(__file__).with_name("pusht_keypoints.json")).read_text())["block_local_keypoints"]
)


def t_polygons(pose: np.ndarray) -> list[np.ndarray]:
    """World vertices of the T's two parts (bar, stem) at ``pose`` = (x, y, angle) of the body origin."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return [np.asarray(part) @ rot.T + pose[:2] for part in (BAR, STEM)]


def t_geometry(pose: np.ndarray) -> MultiPolygon:
    """The T at ``pose`` as a shapely MultiPolygon (the two parts share an edge, as in the original)."""
    from shapely.geometry import MultiPolygon, Polygon

    return MultiPolygon([Polygon(p) for p in t_polygons(pose)])


@cache
def goal_geometry() -> MultiPolygon:
    """The goal T (area 6300 px^2), made once."""
    return t_geometry(GOAL_POSE)


def coverage(block_pose: np.ndarray) -> float:
    """Share of the goal T covered by the block at ``block_pose``."""
    import shapely

    goal = goal_geometry()
    return float(shapely.intersection(goal, t_geometry(block_pose)).area / goal.area)


class PushTSim:
    """The pymunk world alone: set a state, step actions, read poses. The env and the expert both use it.

    Example::

        >>> sim = PushTSim()
        >>> sim.set_state(np.array([100.0, 100.0, 256.0, 256.0, np.pi / 4]))
        >>> round(coverage(sim.block_pose), 3)  # a state names the body's position, not the goal T's pose
        0.298
    """

    def __init__(self) -> None:
        import pymunk

        self.space = pymunk.Space()
        self.space.gravity = (0, 0)
        self.space.damping = 0
        for a, b in WALLS:
            wall = pymunk.Segment(self.space.static_body, a, b, 2)
            self.space.add(wall)
        self.agent = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.agent.position = (256, 400)
        self.space.add(self.agent, pymunk.Circle(self.agent, AGENT_RADIUS))
        moment = 2 * pymunk.moment_for_poly(1, BAR)  # the original counts the bar twice (docs/envs.md 1.1)
        self.block = pymunk.Body(1, moment)
        shapes = [pymunk.Poly(self.block, BAR), pymunk.Poly(self.block, STEM)]
        self.block.center_of_gravity = (0, 45)  # unweighted mean of the two centroids, as in the original
        self.space.add(self.block, *shapes)
        self.n_contact_points = 0
        if hasattr(self.space, "on_collision"):  # pymunk 7
            self.space.on_collision(None, None, post_solve=self._count_contacts)
        else:  # pymunk 6 (Diffusion Policy's data): every shape here has collision type 0
            self.space.add_collision_handler(0, 0).post_solve = self._count_contacts

    def _count_contacts(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        self.n_contact_points += len(arbiter.contact_point_set.points)

    def set_state(self, state: np.ndarray, legacy: bool = True, agent_velocity=(0.0, 0.0)) -> None:
        """Place [agent_x, agent_y, block_x, block_y, angle]; legacy order sets position, then angle."""
        self.agent.position = tuple(state[:2])
        self.agent.velocity = tuple(agent_velocity)
        self.block.angle = 0.0  # the original builds a fresh body (angle 0) before setting the state
        if legacy:
            self.block.position = tuple(state[2:4])
            self.block.angle = float(state[4])
        else:
            self.block.angle = float(state[4])
            self.block.position = tuple(state[2:4])
        self.block.velocity = (0, 0)
        self.block.angular_velocity = 0
        self.space.step(1.0 / SIM_HZ)

    def set_pose(self, agent_xy: np.ndarray, agent_velocity: np.ndarray, block_pose: np.ndarray) -> None:
        """Restore an exact state (no settling step): for simulating on a copy."""
        self.agent.position = tuple(agent_xy)
        self.agent.velocity = tuple(agent_velocity)
        self.block.angle = float(block_pose[2])  # angle first: setting it rotates about the CoG
        self.block.position = tuple(block_pose[:2])
        self.block.velocity = (0, 0)
        self.block.angular_velocity = 0

    def step(self, action: np.ndarray) -> None:
        """One 10 Hz control step: 10 PD substeps toward ``action`` (never clipped, as in the original)."""
        import pymunk

        dt = 1.0 / SIM_HZ
        target = pymunk.Vec2d(float(action[0]), float(action[1]))
        for _ in range(SIM_HZ // CONTROL_HZ):
            accel = K_P * (target - self.agent.position) + K_V * (pymunk.Vec2d(0, 0) - self.agent.velocity)
            self.agent.velocity += accel * dt
            self.space.step(dt)

    @property
    def agent_xy(self) -> np.ndarray:
        return np.array(self.agent.position)

    @property
    def agent_velocity(self) -> np.ndarray:
        return np.array(self.agent.velocity)

    @property
    def block_pose(self) -> np.ndarray:
        """(x, y, raw angle) of the block's body origin."""
        return np.array([*self.block.position, self.block.angle])


class PushTEnv(gym.Env):
    """Gymnasium PushT: ``obs_type="state"`` (5: agent xy, block xy, angle) or ``"keypoints"`` (40: the 9 block
    keypoints and the agent xy, then the visibility mask, Diffusion Policy's layout; policies use the first 20).

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/PushT-v0", obs_type="keypoints")
        >>> obs, info = env.reset(seed=100000)
        >>> obs.shape, info["coverage"]
        ((40,), 0.0)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        obs_type: str = "state",
        render_mode: str | None = None,
        render_size: int = 96,
        legacy: bool = True,
        keypoint_visible_rate: float = 1.0,
    ) -> None:
        if obs_type not in ("state", "keypoints"):
            raise ValueError(f"obs_type must be 'state' or 'keypoints', got {obs_type!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.obs_type, self.render_mode, self.render_size = obs_type, render_mode, render_size
        self.legacy, self.keypoint_visible_rate = legacy, keypoint_visible_rate
        self.action_space = spaces.Box(0, WINDOW, shape=(2,), dtype=np.float64)
        # Diffusion Policy declares positions in [0, 512], but its legacy reset can start the T a little outside
        # the window (522 px seen over 3000 seeds); the bounds below leave room for that.
        lo, hi = -OBS_MARGIN, WINDOW + OBS_MARGIN
        if obs_type == "state":
            self.observation_space = spaces.Box(
                np.array([lo, lo, lo, lo, 0.0]), np.array([hi, hi, hi, hi, 2 * np.pi]), dtype=np.float64
            )
        else:
            low = np.concatenate([np.full(20, lo), np.zeros(20)])
            high = np.concatenate([np.full(20, hi), np.ones(20)])
            self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.sim = PushTSim()
        self._reset_rng: np.random.RandomState | None = None
        self._last_action: np.ndarray | None = None
        self._mask = np.ones(20)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._reset_rng is None:
            # Diffusion Policy's draw: RandomState(seed), in this order (docs/envs.md 1.4)
            self._reset_rng = np.random.RandomState(seed if seed is not None else self.np_random.integers(2**31))
        rs = self._reset_rng
        state = np.array(
            [
                rs.randint(50, 450),
                rs.randint(50, 450),
                rs.randint(100, 400),
                rs.randint(100, 400),
                rs.randn() * 2 * np.pi - np.pi,
            ],
            dtype=np.float64,
        )
        if options and options.get("reset_to_state") is not None:
            state = np.asarray(options["reset_to_state"], dtype=np.float64)
            if state.shape != (5,) or not np.isfinite(state).all():
                raise ValueError(
                    f"reset_to_state must be 5 finite numbers [agent_x, agent_y, block_x, block_y, angle], got {state}"
                )
        self.sim = PushTSim()  # a fresh world every episode, as the original, so no contact cache carries over
        self.sim.set_state(state, legacy=self.legacy)
        self._last_action = None
        return self._obs(), self._info(with_step=False)

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,) or not np.isfinite(action).all():
            raise ValueError(f"PushT action must be a finite target position [x, y], got {action!r}")
        self._last_action = action
        self.sim.n_contact_points = 0
        self.sim.step(action)
        cov = coverage(self.sim.block_pose)
        reward = float(np.clip(cov / SUCCESS_COVERAGE, 0, 1))
        terminated = cov > SUCCESS_COVERAGE
        return self._obs(), reward, terminated, False, self._info(cov)

    def keypoints(self) -> np.ndarray:
        """The 9 block keypoints in world coordinates [9, 2] (Diffusion Policy's order)."""
        pose = self.sim.block_pose
        c, s = np.cos(pose[2]), np.sin(pose[2])
        return BLOCK_KEYPOINTS @ np.array([[c, -s], [s, c]]).T + pose[:2]

    def _obs(self) -> np.ndarray:
        pose = self.sim.block_pose
        if self.obs_type == "state":
            return np.array([*self.sim.agent_xy, *pose[:2], pose[2] % (2 * np.pi)])
        kps = self.keypoints()
        if self.keypoint_visible_rate < 1:
            visible = self.np_random.random(9) < self.keypoint_visible_rate
            self._mask = np.concatenate([np.repeat(visible, 2), [1.0, 1.0]]).astype(np.float64)
        return np.concatenate([kps.reshape(-1), self.sim.agent_xy, self._mask])

    def _info(self, cov: float | None = None, with_step: bool = True) -> dict:
        cov = coverage(self.sim.block_pose) if cov is None else cov
        info = {
            "pos_agent": self.sim.agent_xy,
            "vel_agent": self.sim.agent_velocity,
            "block_pose": self.sim.block_pose,
            "goal_pose": GOAL_POSE.copy(),
            "coverage": cov,
            "is_success": cov > SUCCESS_COVERAGE,
        }
        if with_step:
            info["n_contacts"] = int(np.ceil(self.sim.n_contact_points / (SIM_HZ // CONTROL_HZ)))
        return info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return render_scene(self.sim.agent_xy, self.sim.block_pose, self.render_size, self._last_action)


def render_scene(
    agent_xy: np.ndarray, block_pose: np.ndarray, size: int = 96, action: np.ndarray | None = None
) -> np.ndarray:
    """RGB image [size, size, 3] of the scene in the original's colours (goal, walls, T, agent, action cross)."""
    import cv2

    img = np.full((WINDOW, WINDOW, 3), 255, dtype=np.uint8)
    for part in t_polygons(GOAL_POSE):
        cv2.fillPoly(img, [np.round(part).astype(np.int32)], (144, 238, 144))
    for a, b in WALLS:
        cv2.line(img, a, b, (211, 211, 211), 4)
    for part in t_polygons(block_pose):
        pts = np.round(part).astype(np.int32)
        cv2.fillPoly(img, [pts], (142, 163, 183))
        cv2.polylines(img, [pts], True, (119, 136, 153), 4)
    center = tuple(int(v) for v in np.round(agent_xy))
    cv2.circle(img, center, int(AGENT_RADIUS), (65, 105, 225), -1)
    cv2.circle(img, center, int(AGENT_RADIUS) - 4, (78, 126, 255), -1)
    img = cv2.resize(img, (size, size), interpolation=cv2.INTER_LINEAR)
    if action is not None:
        m = np.round(np.asarray(action) * size / WINDOW).astype(int)
        length, thick = max(1, int(8 / 96 * size)), max(1, int(1 / 96 * size))
        cv2.drawMarker(img, tuple(int(v) for v in m), (255, 0, 0), cv2.MARKER_CROSS, length, thick)
    return img


def keypoint_obs_from_data(data: dict) -> np.ndarray:
    """Policy observations [N, 20] from PushT demo arrays: the 9 keypoints (flattened), then the agent xy."""
    return np.concatenate([data["keypoint"].reshape(len(data["keypoint"]), -1), data["state"][:, :2]], 1)


def keypoint_obs_from_env(obs: np.ndarray) -> np.ndarray:
    """The policy's 20 dims of the env's 40-dim keypoint observation (keypoints and agent; no visibility mask)."""
    return obs[..., :20]


TASK = TaskSpec(
    name="pusht",
    env_id="falcon/PushT-v0",
    entry_point="envs.pusht:PushTEnv",
    obs_dim=20,
    action_dim=2,
    max_steps=300,
    success_rule=f"coverage of the goal T > {SUCCESS_COVERAGE} (the episode ends there); score: max reward",
    env_kwargs={"obs_type": "keypoints"},
    obs_type="keypoints",
    expert="envs.pusht_expert:expert_episode",
    expert_name="PushTExpert (simulated-push planner)",
    data_keys=("state", "keypoint", "action"),
    obs_from_data=keypoint_obs_from_data,
    obs_from_env=keypoint_obs_from_env,
    dp_tasks=("pusht_lowdim",),
)
