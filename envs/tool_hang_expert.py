"""Scripted expert for RoboMimic ToolHang (robosuite ``ToolHang``), from privileged state.

The scene (docs/envs.md section 4): a stand with a 1 cm square mount tube (its walls 15 cm tall, at
(-0.08, 0.045)), and lying flat on the table the frame (an inverted L: a 7.5 mm square rod with a grip and a
pointed tip, a 9.5 cm bar across its top, a 1.2 cm tab up at the bar's free end) and the tool (a wrench: a
handle with a grip in the middle and a ring at each end, the larger ring's inner radius 1.05 cm). Success: the
frame's rod stands in the tube with its tip near the stand's base, and the tool hangs by its large ring on the
bar, untouched.

The choreography (one phase machine, the smooth reference-following hand of ``envs.robomimic_expert``):

- frame: grasp the rod's grip from above, fingers closing along the bar, the hand leaning toward the tip; lift;
  turn it upright with the bar toward the robot (-x) and the tip over the tube; centre the rod on the tube's
  axis and lower it in; let go and back off along the hand's axis.
- tool: grasp its grip from above, fingers across the handle; lift; carry it clear of the frame and turn it so
  the handle lies level across the frame's plane and the large ring's plane leans 55 degrees from upright (its
  top further in along the bar); bring the ring's top over the tab, in past it, and down onto the bar while the
  ring's bottom stays out beyond the bar's free end; let go: the tool swings down and hangs with the bar through
  the ring, the tab keeping it on; back off.

While an object is held, the hand's target is computed from the object's target pose and the object's pose in the
hand as measured at that step, so slip in the grasp is corrected as it happens.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .robomimic import RoboMimicEnv
from .robomimic_expert import CLOSE, OPEN, _expm, _WristHand, down_rotation, run_expert

UP = np.array([0.0, 0.0, 1.0])


def _frame_from(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The rotation whose x and z axes are ``x`` and ``z`` (orthogonal unit vectors); y completes it."""
    return np.stack([x, np.cross(z, x), z], axis=1)


class ToolHangExpert(_WristHand):
    """ToolHang: the frame into the stand, then the tool onto the frame's bar.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/ToolHang-v0"); obs, info = env.reset(seed=100000)
        >>> expert = ToolHangExpert(env.unwrapped)
        >>> obs, reward, terminated, truncated, info = env.step(expert.act())
        >>> round(ToolHangExpert(env.unwrapped, grasp_spread=0.02, seed=3).grasp_along, 4)  # m along the grip
        0.0195

    Args:
        env: the RoboMimic ToolHang env, just reset.
        grasp_spread: the tool is grasped ``grasp_along`` metres from its grip's centre along the grip (the
            tool's local x), drawn uniformly from [-grasp_spread, grasp_spread] for the episode (0: centred, the
            default). Demos made with a spread show the hooking from off-centre grasps, as a policy makes them
            (its hooking compensates: the hand's target follows the grasp as measured after the lift).
        seed: seeds the draw (the episode's reset seed, so a demo is reproducible).
    """

    first_phase = "settle"
    HOME_YAW = np.pi / 2  # the hand's yaw at reset
    SAFE_Z = 1.15  # hand height for moves over the frame
    # the frame
    BAR = np.array([-1.0, 0.0, 0.0])  # the bar's heading once the frame stands (rod to free end): toward the robot
    FRAME_TILT = 0.7  # rad: the grasp leans from straight down toward the rod's tip (standing: the hand points
    # sideways and down, which the arm reaches; level, it runs into its joint limits)
    LIFT_Z = 1.0  # hand height after the frame's grasp
    ABOVE_TUBE = 0.05  # tip height over the tube's top while the frame turns upright
    CENTRED = 0.0008  # m: the rod's ends this close to the tube's axis before it goes in (it has 1.25 mm play)
    INSERT_SPEED = 0.003  # m per step while the rod goes down the tube
    SHIFT_GAIN = 0.05  # of the rod's offset from the tube's axis, added to the hand's target per step
    # the tool
    TOOL_TILT = 0.4  # rad: the grasp leans from straight down about the fingers' closing axis (0: the arm reaches
    # the hooking pose only at its joint limits)
    TURN_AT = np.array([-0.25, -0.12, 1.12])  # where the held tool's ring is while the tool turns, clear of the frame
    HOOK_TILT = 0.96  # rad: the ring's plane from upright while it hooks over the bar
    # the ring's centre, in along the bar from its free end and up from the bar's axis (m): above the tab, then over
    # the bar inside the tab, then down until the ring's top nearly rests on the bar (the ring's inner radius is
    # 9.7 mm; the bar is 7.5 mm thick, the tab 12 mm above it and 7.5 mm long: level, the ring cannot pass it)
    ALIGN_IN, HOOK_IN = -0.011, 0.004
    OVER_TAB, HOOK_UP = 0.016, 0.0035
    THREAD_SPEED = 0.001  # m per step along the bar
    TOOL_GAIN = 0.1  # of the ring's miss (when under 4 mm), added to the hand's target per step
    MAX_GRASP_SPREAD = 0.03  # m: the grip is 8 cm long; the fingers stay on it

    def __init__(self, env: RoboMimicEnv, grasp_spread: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= grasp_spread <= self.MAX_GRASP_SPREAD:
            raise ValueError(f"grasp_spread must be in [0, {self.MAX_GRASP_SPREAD}] m, got {grasp_spread}")
        # its own stream (not the env's, nor DART's): the same seed gives the same grasp with or without noise
        rng = np.random.default_rng([seed, 0x7001])
        self.grasp_along = float(rng.uniform(-grasp_spread, grasp_spread)) if grasp_spread > 0 else 0.0
        super().__init__(env)
        sim, env_ = self.sim, self.sim_env
        self.frame_body = env_.obj_body_id["frame"]
        self.tool_body = env_.obj_body_id["tool"]
        self.frame_grip = sim.model.geom_name2id("frame_grip_frame")
        self.tool_grip = sim.model.geom_name2id("tool_grip_g0")
        self.sites = env_.obj_site_id
        walls = [sim.data.geom_xpos[env_.obj_geom_id[f"stand_wall_{i}"]] for i in range(4)]
        self.tube = np.mean(walls, axis=0)[:2]  # the tube's axis in xy
        self.tube_top = float(walls[0][2] + sim.model.geom_size[env_.obj_geom_id["stand_wall_0"]][2])
        self.base_top = float(
            sim.data.geom_xpos[env_.obj_geom_id["stand_base"]][2]
            + sim.model.geom_size[env_.obj_geom_id["stand_base"]][2]
        )

    def site(self, name: str) -> np.ndarray:
        return np.array(self.sim.data.site_xpos[self.sites[name]])

    def held(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """The hand's pose in the object's frame (position, rotation), as now."""
        pos, rot = self.body_pose(body)
        return rot.T @ (self.pos - pos), rot.T @ self.rot

    def hand_for(self, body: int, point: np.ndarray, point_at: np.ndarray, rot: np.ndarray) -> tuple:
        """The hand pose that puts the held object at orientation ``rot`` with its point ``point`` (world, now) at
        ``point_at``, the object held as when the grasp was recorded (``memo["held"]``)."""
        pos, obj_rot = self.body_pose(body)
        in_obj_hand, in_obj_rot = self.memo["held"]
        local_point = obj_rot.T @ (point - pos)
        target_obj_pos = point_at - rot @ local_point
        return target_obj_pos + rot @ in_obj_hand, rot @ in_obj_rot

    def frame_grasp_rot(self, axes: np.ndarray) -> np.ndarray:
        """Down at the grasp yaw, tilted by ``TILT`` about the closing axis so the hand leans toward the rod's tip
        (standing, the hand then points forward and down, a pose the arm reaches)."""
        rot = down_rotation(float(self.memo["yaw"]))
        tilted = _expm(rot[:, 0] * self.FRAME_TILT) @ rot
        if tilted[:, 2] @ axes[:, 2] > 0:  # leaning toward the bar: the other way
            tilted = _expm(-rot[:, 0] * self.FRAME_TILT) @ rot
        self.memo["grasp_rot"] = tilted
        return tilted

    def upright(self) -> np.ndarray:
        """The frame's orientation standing: its rod (local z) up, its bar (local -x) along ``BAR``."""
        return _frame_from(-self.BAR, UP)

    def _insert(self) -> np.ndarray:
        """Turn the held frame upright over the tube, centre its rod on the tube's axis, and lower it in.

        The hand's target comes from the grasp as recorded after the lift, plus a slowly integrated shift that
        cancels what remains of the rod's offset from the tube's axis (the hand's tracking error, slip)."""
        tip, mount = self.site("frame_tip_site"), self.site("frame_mount_site")
        offset = self.tube - (tip[:2] + mount[:2]) / 2
        if self.phase == "turn":
            height = self.tube_top + self.ABOVE_TUBE
        elif self.phase == "align":
            height = self.tube_top + 0.01
        else:
            self.memo["depth"] = max(float(self.memo["depth"]) - self.INSERT_SPEED, self.base_top + 0.004)
            height = float(self.memo["depth"])
        if self.phase != "turn":
            self.memo["shift"] = np.clip(np.asarray(self.memo["shift"]) + self.SHIFT_GAIN * offset, -0.02, 0.02)
        hand_pos, hand_rot = self.hand_for(self.frame_body, tip, np.array([*self.tube, height]), self.upright())
        hand_pos[:2] += np.asarray(self.memo["shift"])
        if self.phase == "turn":
            if np.linalg.norm(self.ref_pos - hand_pos) < 1e-3 and self.errors(hand_pos, hand_rot)[1] < 0.02:
                self._to("align")
        elif self.phase == "align":
            centred = max(np.linalg.norm(tip[:2] - self.tube), np.linalg.norm(mount[:2] - self.tube)) < self.CENTRED
            if centred and self.phase_steps > 10 or self.phase_steps > 80:
                self.memo["depth"] = height
                self._to("insert")
        elif tip[2] < self.base_top + 0.012 or self.phase_steps > 120:
            self.memo["release"], self.memo["release_rot"] = self.pos, self.rot
            self._to("release")
        return self.command(hand_pos, hand_rot, CLOSE, speed=None if self.phase == "turn" else self.SLOW)

    def _act(self) -> np.ndarray:
        if self.phase == "settle":  # the objects start a little above the table and drop
            if self.phase_steps >= 10:
                self._to("approach")
            return self.command(self.pos, self.rot, OPEN)
        if self.phase in ("approach", "descend", "grasp"):
            grip = np.array(self.sim.data.geom_xpos[self.frame_grip])
            axes = np.array(self.sim.data.geom_xmat[self.frame_grip]).reshape(3, 3)
            if self.phase != "grasp":
                # closing along the frame's +x (the bar's way): the other way round, the turn upright runs the
                # wrist into its limits
                self.memo["yaw"] = self.wrist_yaw(float(np.arctan2(axes[1, 0], axes[0, 0])), 2 * np.pi)
            return self.pick(grip, self.frame_grasp_rot(axes), above=0.08, depth=0.002)
        if self.phase == "lift":
            target = np.array([*np.asarray(self.memo["grasp"])[:2], self.LIFT_Z])
            if self.pos[2] > self.LIFT_Z - 0.03:
                self.memo["held"] = self.held(self.frame_body)
                self.memo["shift"] = np.zeros(2)
                self._to("turn")
            return self.command(target, np.asarray(self.memo["grasp_rot"]), CLOSE)
        if self.phase in ("turn", "align", "insert"):
            return self._insert()
        if self.phase == "release":
            return self.let_go(np.asarray(self.memo["release_rot"]), 8, "back")
        if self.phase == "back":  # out along the hand's axis, then up over the frame
            rot = np.asarray(self.memo["release_rot"])
            target = np.asarray(self.memo["release"]) - 0.08 * rot[:, 2]
            if self.phase_steps > 10:
                target[2] = self.SAFE_Z
                if self.pos[2] > self.SAFE_Z - 0.02:
                    self.cmd_yaw = self.hand_yaw  # the hand turns down from here
                    self._to("t_approach")
            return self.command(target, rot, OPEN)
        return self._tool()

    def tool_axes(self) -> np.ndarray:
        return np.array(self.sim.data.body_xmat[self.tool_body]).reshape(3, 3)

    def hooking(self, inward: np.ndarray) -> np.ndarray:
        """The tool's orientation for hooking its large ring over the bar: the handle (local x, ring to grip) level
        and across the frame's plane, the ring's plane tilted ``HOOK_TILT`` from upright so its top is further in
        along the bar than its bottom (the top passes over the tab and lands on the bar inside it while the bottom
        stays out past the free end; let go, the tool swings down with the bar through the ring). The ring's axis
        (local z) then points out along the bar and up, the hand in along it and down."""
        axis = -np.cos(self.HOOK_TILT) * inward + np.sin(self.HOOK_TILT) * UP
        return _frame_from(np.cross(UP, -inward), axis)

    def _tool(self) -> np.ndarray:
        """Pick the tool by its grip, thread its large ring over the bar's free end past the tab, let go."""
        ring = self.site("tool_hole1_center")
        if self.phase in ("t_approach", "t_descend", "t_grasp"):
            grip = np.array(self.sim.data.geom_xpos[self.tool_grip]) + self.grasp_along * self.tool_axes()[:, 0]
            if self.phase != "t_grasp":
                axes = self.tool_axes()  # closing along the tool's +y: held level, the fingers then close along -z
                self.memo["yaw"] = self.wrist_yaw(float(np.arctan2(axes[1, 1], axes[0, 1])), 2 * np.pi)
            rot = self.down(float(self.memo["yaw"]))
            rot = _expm(rot[:, 0] * self.TOOL_TILT) @ rot
            self.memo["grasp_rot"] = rot
            return self.pick(grip, rot, 0.0, 0.0, height=self.SAFE_Z, prefix="t_", patience=70, then="t_lift")
        if self.phase == "t_lift":
            target = np.array([*np.asarray(self.memo["grasp"])[:2], self.SAFE_Z])
            if self.pos[2] > self.SAFE_Z - 0.03:
                self.memo["held"] = self.held(self.tool_body)
                self.memo["shift"] = np.zeros(3)
                self.memo["lifted"] = ring
                self._to("t_carry")
            return self.command(target, np.asarray(self.memo["grasp_rot"]), CLOSE)
        end, corner = self.site("frame_hang_site"), self.site("frame_intersection_site")
        inward = (corner - end) / np.linalg.norm(corner - end)  # along the bar, from its free end
        s_in, height = {
            "t_over": (self.ALIGN_IN - 0.02, self.OVER_TAB + 0.01),
            "t_align": (self.ALIGN_IN, self.OVER_TAB),
            "t_thread": (self.HOOK_IN, self.OVER_TAB),
            "t_lower": (self.HOOK_IN, self.HOOK_UP),
        }.get(self.phase, (0.0, 0.0))
        goal = end + inward * s_in + UP * height
        if self.phase in ("t_carry", "t_turn"):  # to where it turns, away from the frame
            goal = self.TURN_AT
        if self.phase == "t_thread":  # in along the bar at the speed of THREAD_SPEED
            self.memo["along"] = min(float(self.memo["along"]) + self.THREAD_SPEED, self.HOOK_IN - self.ALIGN_IN)
            goal = end + inward * (self.ALIGN_IN + float(self.memo["along"])) + UP * height
        if self.phase in ("t_align", "t_thread", "t_lower") and np.linalg.norm(goal - ring) < 0.004:
            shift = np.asarray(self.memo["shift"]) + self.TOOL_GAIN * (goal - ring)
            self.memo["shift"] = np.clip(shift, -0.03, 0.03)
        if self.phase == "t_carry":  # as grasped
            if np.linalg.norm(ring - goal) < 0.01:
                self._to("t_turn")
            return self.command(self.pos + goal - ring, np.asarray(self.memo["grasp_rot"]), CLOSE)
        if self.phase == "t_release":
            return self.let_go(np.asarray(self.memo["release_rot"]), 8, "t_back")
        if self.phase == "t_back":  # out of the fingers along the hand's axis, then up
            rot = np.asarray(self.memo["release_rot"])
            target = np.asarray(self.memo["release"]) - 0.08 * rot[:, 2] + UP * 0.05
            return self.command(target, rot, OPEN, speed=self.SLOW)
        hand_pos, hand_rot = self.hand_for(self.tool_body, ring, goal, self.hooking(inward))
        hand_pos += np.asarray(self.memo["shift"])
        if self.phase in ("t_turn", "t_over"):
            if np.linalg.norm(self.ref_pos - hand_pos) < 1e-3 and self.errors(hand_pos, hand_rot)[1] < 0.03:
                self._to({"t_turn": "t_over", "t_over": "t_align"}[self.phase])
        elif self.phase == "t_align":
            if np.linalg.norm(goal - ring) < 0.0005 and self.phase_steps > 10 or self.phase_steps > 120:
                self.memo["along"] = 0.0
                self._to("t_thread")
        elif self.phase == "t_thread":
            if float(self.memo["along"]) >= self.HOOK_IN - self.ALIGN_IN and np.linalg.norm(goal - ring) < 0.001:
                self._to("t_lower")
        elif self.phase == "t_lower":
            if np.linalg.norm(goal - ring) < 0.001 and self.phase_steps > 10 or self.phase_steps > 60:
                self.memo["release"], self.memo["release_rot"] = self.pos, self.rot
                self._to("t_release")
        fast = self.phase in ("t_turn", "t_over")
        return self.command(hand_pos, hand_rot, CLOSE, speed=None if fast else self.SLOW)


def expert_episode(
    task: str,
    seed: int,
    max_steps: int | None = None,
    extra_steps: int = 10,
    noise: float = 0.0,
    noise_prob: float = 0.3,
    grasp_spread: float = 0.0,
    noise_tool_only: bool = False,
) -> dict:
    """One ToolHang episode of the scripted expert from reset seed ``seed`` (records as
    ``envs.robomimic_expert.expert_episode``). With ``noise`` > 0 the executed action is perturbed on ``noise_prob``
    of the steps (DART, ``envs.demo_recorder.Perturbed``): the expert, which reads the state every step, corrects,
    so the demos show recoveries from the off-nominal states a policy's own misses lead to (at the grasp, near the
    hook), not only the expert's one path; ``noise_tool_only`` perturbs only the tool's phases (``t_*``), the
    frame's insertion staying as the clean demos'. ``grasp_spread`` > 0 grasps the tool off its grip's centre, a
    draw per seed (``ToolHangExpert``)."""
    if task != "tool_hang":
        raise ValueError(f"the ToolHang expert plays tool_hang, not {task!r}")
    expert = partial(ToolHangExpert, grasp_spread=grasp_spread, seed=seed)
    when = _in_tool_phase if noise_tool_only else None
    return run_expert(task, expert, seed, max_steps, extra_steps, noise, noise_prob, when)


def _in_tool_phase(expert: ToolHangExpert) -> bool:
    """The expert is at the tool (its phases from the tool's approach on are named ``t_*``)."""
    return expert.phase.startswith("t_")
