"""Phase-based scripted experts for RoboMimic Lift, Can and Square, from privileged robosuite state (the hand
machinery also drives each of Transport's two arms: envs/transport_expert.py).

Each expert picks a target pose for the grip site (position, pointing straight down, a yaw chosen per phase)
and a gripper command, and turns it into an OSC_POSE delta action (docs/envs.md section 4): actions
are goal offsets from the current pose (1 = 0.05 m / 0.5 rad), so ``(target - pos) / 0.05`` puts the goal on
the target; rotations are axis-angle in the world (= base) frame, applied on the left. The grip site's frame is
used (its z axis approaches, its x axis is the fingers' closing direction), not ``robot0_eef_quat``. To keep
demonstrations smooth for a diffusion policy, the hand follows a reference pose that moves toward each phase's
target with capped speed and acceleration, so phase changes never make the action jump (no bang-bang); the
gripper command is -1 (open) or +1 (closed) and switches once per grasp and once per release.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .demo_recorder import Perturbed, record_demo
from .robomimic import RoboMimicEnv

POS_SCALE, ROT_SCALE = 0.05, 0.5  # metres / radians per unit action (robosuite's default OSC_POSE)
OPEN, CLOSE = -1.0, 1.0


def _wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _rotvec(rot: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix (angle in [0, pi])."""
    skew = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    angle = float(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)))
    if angle < 1e-6:
        return 0.5 * skew
    if angle > np.pi - 1e-4:  # axis from the symmetric part: R = 2 a a^T - I at angle pi
        sym = (rot + np.eye(3)) / 2.0
        axis = sym[int(np.argmax(np.diag(sym)))]
        return angle * axis / np.linalg.norm(axis)
    return angle * skew / (2.0 * np.sin(angle))


def down_rotation(yaw: float) -> np.ndarray:
    """Grip-site orientation pointing straight down with its closing (x) axis at ``yaw`` in the world xy plane."""
    x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def _yaw_of(rot: np.ndarray) -> float:
    """Heading of a frame's x axis in the world xy plane."""
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def nearest_yaw(current: float, base: float, period: float) -> float:
    """The angle ``base + k * period`` closest to ``current``."""
    return current + _wrap((base - current) * 2 * np.pi / period) * period / (2 * np.pi)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down (direction kept) to norm at most ``limit``."""
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def _expm(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-angle vector (Rodrigues)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * kx @ kx


class _PhaseExpert:
    """Shared machinery: read the grip site, move a smooth reference pose toward each phase's target, and
    turn the reference into an action.

    The reference moves at most ``speed`` metres and ``TURN`` radians per step and accelerates and brakes at
    ``ACCEL``, so a new phase target never makes the action jump; the action then puts the controller's goal a
    little beyond the reference (gain ``GAIN``), which the hand follows closely.
    """

    first_phase = "approach"
    SPEED, SLOW, ACCEL, TURN = 0.012, 0.008, 0.002, 0.06  # m/step (free, near contact), m/step^2, rad/step
    GAIN = 1.5

    def __init__(self, env: RoboMimicEnv, robot: int = 0) -> None:
        self.env = env
        self.sim_env = env.sim_env
        self.sim = self.sim_env.sim
        arm = self.sim_env.robots[robot]
        self.site_id = arm.eef_site_id["right"]
        # the controller reads deltas in the robot's base frame: world-aligned for the one-arm tasks, turned by
        # +-pi/2 about z for Transport's opposed arms (None = aligned, the world vectors go through unchanged)
        base = np.array(self.sim.data.body_xmat[self.sim.model.body_name2id(arm.robot_model.root_body)]).reshape(3, 3)
        self.base_rot = None if np.allclose(base, np.eye(3), atol=1e-9) else base
        self.reset()

    def reset(self) -> None:
        """Start a new episode (call after ``env.reset``)."""
        self.phase, self.phase_steps = self.first_phase, 0
        self.ref_pos, self.ref_rot, self.ref_vel = self.pos, self.rot, np.zeros(3)
        self.memo: dict[str, np.ndarray | float] = {}

    def _to(self, phase: str) -> None:
        self.phase, self.phase_steps = phase, 0

    @property
    def pos(self) -> np.ndarray:
        return np.array(self.sim.data.site_xpos[self.site_id])

    @property
    def rot(self) -> np.ndarray:
        return np.array(self.sim.data.site_xmat[self.site_id]).reshape(3, 3)

    def body_pose(self, body_id: int) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.sim.data.body_xpos[body_id]), np.array(self.sim.data.body_xmat[body_id]).reshape(3, 3)

    def errors(self, target_pos: np.ndarray, target_rot: np.ndarray) -> tuple[float, float]:
        """Position (m) and orientation (rad) distance of the grip site from a target pose."""
        return float(np.linalg.norm(target_pos - self.pos)), float(np.linalg.norm(_rotvec(target_rot @ self.rot.T)))

    def _advance_reference(self, target_pos: np.ndarray, target_rot: np.ndarray, speed: float) -> None:
        gap = target_pos - self.ref_pos
        dist = float(np.linalg.norm(gap))
        if dist < 1e-9:
            want = np.zeros(3)
        else:  # brake in time: v <= sqrt(2 a d)
            want = gap / dist * min(speed, np.sqrt(2.0 * self.ACCEL * dist))
        self.ref_vel = self.ref_vel + _clip_norm(want - self.ref_vel, self.ACCEL)
        if float(np.linalg.norm(self.ref_vel)) >= dist:
            self.ref_pos, self.ref_vel = np.array(target_pos, dtype=np.float64), np.zeros(3)
        else:
            self.ref_pos = self.ref_pos + self.ref_vel
        turn = _clip_norm(_rotvec(target_rot @ self.ref_rot.T), self.TURN)
        self.ref_rot = _expm(turn) @ self.ref_rot

    def pick(
        self,
        obj: np.ndarray,
        rot: np.ndarray,
        above: float,
        depth: float,
        *,
        height: float | None = None,
        prefix: str = "",
        near: float = 0.015,
        reached: float = 0.008,
        patience: int = 30,
        then: str = "lift",
    ) -> np.ndarray:
        """Approach ``above`` the object (or at the absolute ``height``, to clear walls), descend slowly to ``depth``
        relative to it (until within ``reached`` m or ``patience`` steps), close for 8 steps, then go to ``then``.

        The phases are ``prefix`` + approach / descend / grasp; the approach ends within ``near`` m and 0.08 rad of
        its target. The grasp point is kept in ``memo["grasp"]``.
        """
        if self.phase == prefix + "approach":
            target = obj + [0.0, 0.0, above] if height is None else np.array([*obj[:2], height])
            dp, dr = self.errors(target, rot)
            if dp < near and dr < 0.08:
                self._to(prefix + "descend")
            return self.command(target, rot, OPEN)
        if self.phase == prefix + "descend":
            target = obj + [0.0, 0.0, depth]
            if self.errors(target, rot)[0] < reached or self.phase_steps > patience:
                self.memo["grasp"] = target
                self._to(prefix + "grasp")
            return self.command(target, rot, OPEN, speed=self.SLOW)
        if self.phase_steps >= 8:
            self._to(then)
        return self.command(np.asarray(self.memo["grasp"]), rot, CLOSE)

    def let_go(self, rot: np.ndarray, steps: int, then: str) -> np.ndarray:
        """Open the gripper where it was when the phase began (``memo["release"]``); after ``steps``, go to ``then``."""
        if self.phase_steps >= steps:
            self._to(then)
        return self.command(np.asarray(self.memo["release"]), rot, OPEN)

    def command(self, target_pos: np.ndarray, target_rot: np.ndarray, grip: float, speed: float | None = None):
        """OSC_POSE action that follows a smooth reference toward the target pose, with gripper command ``grip``."""
        self._advance_reference(np.asarray(target_pos, dtype=np.float64), target_rot, speed or self.SPEED)
        a_pos = self.GAIN * (self.ref_pos - self.pos) / POS_SCALE
        a_rot = _rotvec(self.ref_rot @ self.rot.T) / ROT_SCALE
        if self.base_rot is not None:  # world-frame offset and rotation vector into the base frame
            a_pos, a_rot = self.base_rot.T @ a_pos, self.base_rot.T @ a_rot
        return np.clip(np.concatenate([a_pos, a_rot, [grip]]), -1.0, 1.0).astype(np.float32)

    def act(self) -> np.ndarray:
        """The next 7-dim action."""
        self.phase_steps += 1
        return self._act()

    def _act(self) -> np.ndarray:
        raise NotImplementedError


class _WristHand(_PhaseExpert):
    """The shared hand machinery, plus yaw choices the wrist can make (Transport's arms, ToolHang).

    A down-pointing Panda turns its hand about the vertical mostly with its last joint (range +-2.90 rad), the
    opposite way to the hand's yaw. For a parallel gripper a grasp yaw repeats every pi; of its repeats the arm
    takes the nearest one that its wrist reaches, and turns toward it at most ``YAW_STEP`` per step, so the
    reference (which follows the shortest rotation) goes the chosen way even when that is the long way round.
    """

    WRIST_LIMIT = 2.75  # rad, the last joint's range less a margin
    HOME_YAW = 0.0  # the hand's yaw at reset, fingers closing along the world x axis (robot0: pi)
    YAW_STEP = 0.05  # rad per step, below the reference's turn rate

    def __init__(self, env: RoboMimicEnv, robot: int = 0) -> None:
        super().__init__(env, robot=robot)
        self.wrist_index = self.sim_env.robots[robot]._ref_joint_pos_indexes[-1]

    def reset(self) -> None:
        super().reset()
        # unwrapped (they may pass +-pi), counted from the arm's home yaw: the wrist models below rely on it
        self.hand_yaw = self.cmd_yaw = nearest_yaw(self.HOME_YAW, _yaw_of(self.rot), 2 * np.pi)

    def act(self) -> np.ndarray:
        self.hand_yaw += _wrap(_yaw_of(self.rot) - self.hand_yaw)
        return super().act()

    def wrist_yaw(self, base: float, period: float) -> float:
        """The yaw ``base + k * period`` nearest the hand's among those the wrist can turn to (unwrapped)."""
        wrist = float(self.sim.data.qpos[self.wrist_index])
        near = nearest_yaw(self.hand_yaw, base, period)
        options = [near + k * period for k in range(-3, 4)]
        feasible = [y for y in options if abs(wrist - (y - self.hand_yaw)) <= self.WRIST_LIMIT]
        return min(feasible or options, key=lambda y: abs(y - self.hand_yaw))

    def grasp_then_turn(self, base: float, turn: float, wrist_after: Callable[[float], float]) -> tuple[float, float]:
        """A grasp yaw ``base + k * pi`` and the yaw after turning the held object by ``turn`` (mod 2 pi), with the
        least rotation in all, such that the wrist stays in range at both (unwrapped yaws). At the grasp the wrist
        is predicted from where it is now (the hand is over the object); at the end, where the arm stands
        elsewhere, by ``wrist_after(yaw)``. There is always such a pair: the range is wider than pi."""
        wrist, now = float(self.sim.data.qpos[self.wrist_index]), self.hand_yaw
        near = nearest_yaw(now, base, np.pi)
        pairs = [
            (near + k * np.pi, near + k * np.pi + _wrap(turn) + m * 2 * np.pi) for k in range(-3, 4) for m in (-1, 0, 1)
        ]
        feasible = [
            (g, f)
            for g, f in pairs
            if abs(wrist - (g - now)) <= self.WRIST_LIMIT and abs(wrist_after(f)) <= self.WRIST_LIMIT
        ]
        return min(feasible or pairs, key=lambda p: abs(p[0] - now) + abs(p[1] - p[0]))

    def down(self, yaw: float) -> np.ndarray:
        """The hand's commanded orientation (pointing down), one ``YAW_STEP`` closer to ``yaw``; once per step."""
        self.cmd_yaw += float(np.clip(yaw - self.cmd_yaw, -self.YAW_STEP, self.YAW_STEP))
        return down_rotation(self.cmd_yaw)


class LiftExpert(_PhaseExpert):
    """Lift: over the cube, fingers square to its faces; down, close, lift 15 cm.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Lift-v0"); obs, info = env.reset(seed=100000)
        >>> expert = LiftExpert(env.unwrapped)
        >>> obs, reward, terminated, truncated, info = env.step(expert.act())
    """

    def _act(self) -> np.ndarray:
        cube, cube_rot = self.body_pose(self.sim_env.cube_body_id)
        if "yaw" not in self.memo or self.phase in ("approach", "descend"):  # square to a face, nearest yaw
            self.memo["yaw"] = nearest_yaw(_yaw_of(self.rot), _yaw_of(cube_rot), np.pi / 2)
        rot = down_rotation(float(self.memo["yaw"]))
        if self.phase in ("approach", "descend", "grasp"):
            return self.pick(cube, rot, above=0.06, depth=-0.003)
        target = np.asarray(self.memo["grasp"]) + [0.0, 0.0, 0.15]
        return self.command(target, rot, CLOSE)


class CanExpert(_PhaseExpert):
    """Can: grasp the can from above, carry it high to the near corner of its target quadrant, lower, release, retreat.

    The quadrant's centre is at the edge of the Panda's reach pointing down, so the can goes 5.5 / 6 cm in from the
    quadrant's corner nearest the robot; success needs the hand clear of the can, hence the retreat.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Can-v0"); obs, info = env.reset(seed=100000)
        >>> expert = CanExpert(env.unwrapped)
        >>> obs, reward, terminated, truncated, info = env.step(expert.act())
    """

    CARRY_Z = 1.0
    PLACE_OFFSET = np.array([0.055, 0.06])
    RELEASE_CAN_Z = 0.875  # can centre height at release: its bottom ~1.5 cm above the bin floor

    def _act(self) -> np.ndarray:
        env = self.sim_env
        can, _ = self.body_pose(env.obj_body_id[env.objects[env.object_id].name])
        if "yaw" not in self.memo:  # a cylinder: any heading grasps it; keep the current one
            self.memo["yaw"] = _yaw_of(self.rot)
        rot = down_rotation(float(self.memo["yaw"]))
        place = np.array([*(env.bin2_pos[:2] + self.PLACE_OFFSET), self.CARRY_Z])
        if self.phase in ("approach", "descend", "grasp"):
            return self.pick(can, rot, above=0.08, depth=0.0)
        if self.phase == "lift":
            target = np.array([*np.asarray(self.memo["grasp"])[:2], self.CARRY_Z])
            if self.pos[2] > self.CARRY_Z - 0.05:
                self._to("carry")
            return self.command(target, rot, CLOSE)
        if self.phase == "carry":
            if np.linalg.norm((place - self.pos)[:2]) < 0.01:
                self._to("lower")
            return self.command(place, rot, CLOSE)
        if self.phase == "lower":
            target = place.copy()
            target[2] = self.RELEASE_CAN_Z + (self.pos[2] - can[2])
            if can[2] < self.RELEASE_CAN_Z + 0.005 or self.phase_steps > 40:
                self.memo["release"] = self.pos
                self._to("release")
            return self.command(target, rot, CLOSE, speed=self.SLOW)
        if self.phase == "release":
            return self.let_go(rot, 6, "retreat")
        return self.command(place, rot, OPEN, speed=self.SLOW)


class SquareExpert(_PhaseExpert):
    """Square: grasp the nut's handle across it, lift above the peg, turn the handle toward the robot's side,
    centre the nut over the peg, lower it onto the peg, let go and back off.

    The nut's hole leaves ~6.7 mm of play around the peg at any yaw, so what matters is xy accuracy; the
    handle is turned to the nearest of +-pi/2 and pi (never 0, pointing away from the robot, where the arm
    stalls short of the peg).

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Square-v0"); obs, info = env.reset(seed=100000)
        >>> expert = SquareExpert(env.unwrapped)
        >>> obs, reward, terminated, truncated, info = env.step(expert.act())
    """

    GRASP_OUT = 0.062  # grasp point along the nut's +x (the handle), from its centre
    CARRY_Z = 1.03
    RELEASE_NUT_Z = 0.90  # nut centre height at release: well down the peg (top at 0.95)
    HANDLE_YAWS = (np.pi / 2, np.pi, -np.pi / 2)

    def _act(self) -> np.ndarray:
        env = self.sim_env
        nut, nut_rot = self.body_pose(env.obj_body_id["SquareNut"])
        nut_yaw = _yaw_of(nut_rot)
        peg = np.array(self.sim.data.body_xpos[env.peg1_body_id])
        if self.phase in ("approach", "descend"):
            handle = nut + self.GRASP_OUT * np.array([np.cos(nut_yaw), np.sin(nut_yaw), 0.0])
            self.memo["yaw"] = nearest_yaw(_yaw_of(self.rot), nut_yaw + np.pi / 2, np.pi)  # fingers across it
            rot = down_rotation(float(self.memo["yaw"]))
            if self.phase == "approach":
                target = handle + [0.0, 0.0, 0.06]
                dp, dr = self.errors(target, rot)
                if dp < 0.012 and dr < 0.08 and self.phase_steps > 10:  # the nut settles in ~8 steps
                    self._to("descend")
                return self.command(target, rot, OPEN)
            target = handle + [0.0, 0.0, -0.002]
            if self.errors(target, rot)[0] < 0.006 or self.phase_steps > 30:
                self.memo["grasp"] = target
                self._to("grasp")
            return self.command(target, rot, OPEN, speed=self.SLOW)
        if self.phase == "grasp":
            rot = down_rotation(float(self.memo["yaw"]))
            if self.phase_steps >= 8:
                self._to("lift")
            return self.command(np.asarray(self.memo["grasp"]), rot, CLOSE)
        if self.phase == "lift":
            rot = down_rotation(float(self.memo["yaw"]))
            target = np.array([*np.asarray(self.memo["grasp"])[:2], self.CARRY_Z])
            if self.pos[2] > self.CARRY_Z - 0.04:
                goal = min(self.HANDLE_YAWS, key=lambda y: abs(_wrap(y - nut_yaw)))
                self.memo["yaw"] = float(self.memo["yaw"]) + _wrap(goal - nut_yaw)
                self._to("carry")
            return self.command(target, rot, CLOSE)
        rot = down_rotation(float(self.memo["yaw"]))
        # where the hand must be for the nut to sit over the peg once the hand has turned to its final yaw
        turn = _wrap(float(self.memo["yaw"]) - _yaw_of(self.rot))
        c, s = np.cos(turn), np.sin(turn)
        offset = (self.pos - nut)[:2]
        over_peg = peg[:2] + np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1]])
        if self.phase == "carry":
            target = np.array([*over_peg, self.CARRY_Z])
            aligned = np.linalg.norm(nut[:2] - peg[:2]) < 0.004 and abs(turn) < 0.05
            if aligned and np.linalg.norm(self.ref_pos - target) < 1e-3:
                self._to("insert")
            return self.command(target, rot, CLOSE)
        if self.phase == "insert":
            target = np.array([*over_peg, self.RELEASE_NUT_Z - 0.01 + (self.pos[2] - nut[2])])
            if nut[2] < self.RELEASE_NUT_Z or self.phase_steps > 40:
                self.memo["release"] = self.pos
                self._to("release")
            return self.command(target, rot, CLOSE, speed=self.SLOW)
        if self.phase == "release":
            return self.let_go(rot, 6, "retreat")
        return self.command(np.asarray(self.memo["release"]) + [0.0, 0.0, 0.1], rot, OPEN, speed=self.SLOW)


EXPERTS: dict[str, type[_PhaseExpert]] = {"lift": LiftExpert, "can": CanExpert, "square": SquareExpert}


def expert_episode(task: str, seed: int, max_steps: int | None = None, extra_steps: int = 10) -> dict:
    """Run the scripted expert for one episode of ``task`` from reset seed ``seed``; return its records.

    The episode ends ``extra_steps`` after the first success (short demos) or at ``max_steps`` (default: the
    task's runner length). Records, one row per env step with the observation before the action: ``obs``
    [T, D] and ``action`` [T, 7] (float32); outcome: ``success``, ``max_reward``, ``final_reward``, ``steps``,
    ``first_success`` (step count when success first held, or -1).
    """
    if task not in EXPERTS:
        raise ValueError(f"no scripted expert for {task!r} here; available: {sorted(EXPERTS)}")
    return run_expert(task, EXPERTS[task], seed, max_steps, extra_steps)


def run_expert(
    task: str,
    expert: Callable[[RoboMimicEnv], Any],
    seed: int,
    max_steps: int | None,
    extra_steps: int,
    noise: float = 0.0,
    noise_prob: float = 0.3,
    noise_when: Callable[[Any], bool] | None = None,
) -> dict:
    """One episode of ``expert`` (built on the env after its reset; its ``act`` gives each action) on ``task``;
    with ``noise`` > 0 the executed actions are perturbed (``Perturbed``) and the expert's clean ones recorded:
    on every step, or with ``noise_when`` (a test of the expert, as its phase) only on the steps it passes."""
    env = RoboMimicEnv(task)
    max_steps = env.max_steps if max_steps is None else max_steps
    stepped = Perturbed(env, noise, noise_prob, seed) if noise > 0 else env
    try:
        obs, _ = stepped.reset(seed=seed)
        agent = expert(env)
        if noise > 0 and noise_when is not None:
            stepped.active = lambda: noise_when(agent)
        return record_demo(stepped, obs, agent.act, seed, max_steps, extra_steps)
    finally:
        env.close()
