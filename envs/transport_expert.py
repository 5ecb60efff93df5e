"""Scripted two-arm expert for RoboMimic Transport (robosuite ``TwoArmTransport``), from privileged state.

The scene (docs/envs.md section 4): two Pandas face each other across a gap, robot0 at y = -0.81 and robot1 at
y = +0.81. On robot0's table stands the start bin, closed by a lid with a handle, with the hammer (the payload)
inside; on robot1's table the target bin, holding a 4 cm cube (the trash), and the trash bin. Success: the hammer
touches the target bin's floor and the trash the trash bin's floor.

The choreography, one phase machine per arm (each the smooth reference-following hand of
``envs.robomimic_expert``), joined by three flags (``offered``, ``taken``, ``clear``):

- robot0: grasp the lid's handle, lift the lid and set it down on the table beside the bin; grasp the hammer's
  handle near the head, lift it clear of the bin, turn it so the free end of the handle points at robot1 and hold
  it out over the gap (``offered``); once robot1 holds it (``taken``), let go, rise clear of it (``clear``) and
  back off.
- robot1, meanwhile: pick the trash out of the target bin and drop it into the trash bin (and pick it again, up
  to three times, when the cube stays behind or hangs off the finger pads at the lift, or is not on the trash
  bin's floor once the drop has settled); wait by the gap; when the hammer is offered, grasp the free end of its
  handle (``taken``); once robot0 is clear, carry the hammer over the target bin, lower it onto the floor and let
  go.

The 14-dim action is robot0's 7 numbers, then robot1's. Each arm's controller reads its deltas in its own base
frame (turned +-pi/2 about z), which the shared machinery accounts for.
"""

from __future__ import annotations

import numpy as np

from .robomimic import RoboMimicEnv
from .robomimic_expert import CLOSE, OPEN, _wrap, _WristHand, _yaw_of, nearest_yaw, run_expert


def _heading(v: np.ndarray) -> float:
    """Heading of a vector's projection on the world xy plane."""
    return float(np.arctan2(v[1], v[0]))


class _HammerView:
    """The hammer's handle from the sim: centre, unit axis toward the head."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.geom = sim.model.geom_name2id("payload_handle")

    def centre(self) -> np.ndarray:
        return np.array(self.sim.data.geom_xpos[self.geom])

    def axis(self) -> np.ndarray:
        return np.array(self.sim.data.geom_xmat[self.geom]).reshape(3, 3)[:, 2]

    def point(self, along: float) -> np.ndarray:
        """The point ``along`` metres from the handle's centre toward the head (negative: toward the free end)."""
        return self.centre() + along * self.axis()


class _TransportArm(_WristHand):
    """One of Transport's arms, its phases joined to the other arm's by the shared ``flags``."""

    def __init__(self, env: RoboMimicEnv, robot: int, flags: dict[str, bool]) -> None:
        self.flags = flags
        super().__init__(env, robot=robot)


class _LidAndHammerArm(_TransportArm):
    """robot0: the lid off the start bin, then the hammer out of it and over to robot1."""

    HOME_YAW = np.pi

    LID_LIFT = 0.10  # m above the grasp before moving aside
    LID_PLACE = np.array([-0.17, -0.45])  # on robot0's table, beside the start bin
    LID_RELEASE_Z = 0.86  # grip-site height when the lid is let go (its plate ~1 cm above the table)
    SAFE_Z = 1.05  # height for moves across the bin's walls
    HAMMER_GRASP = 0.075  # along the handle from its centre toward the head (the head starts at 0.1)
    HANDOVER = np.array([0.0, -0.075, 1.05])  # where the hand holds the hammer out
    # the wrist there with the hand at yaw pi (its yaw at reset; unwrapped from it), measured: the arm's other
    # joints turn the hand too, so the wrist angle for a yaw differs from pose to pose (over the bin: ~0.0)
    OFFER_WRIST_AT_PI = 0.78

    def offer_wrist(self, yaw: float) -> float:
        """The wrist angle at the handover pose for an (unwrapped) hand yaw."""
        return self.OFFER_WRIST_AT_PI - (yaw - np.pi)

    def __init__(self, env: RoboMimicEnv, flags: dict[str, bool]) -> None:
        super().__init__(env, 0, flags)
        transport = self.sim_env.transport
        self.lid_geom = transport.lid_handle_geom_ids[0]
        self.hammer = _HammerView(self.sim)

    def _act(self) -> np.ndarray:
        if self.phase in ("approach", "descend", "grasp"):  # the lid's handle, fingers across its thickness
            handle = np.array(self.sim.data.geom_xpos[self.lid_geom])
            thickness_axis = np.array(self.sim.data.geom_xmat[self.lid_geom]).reshape(3, 3)[:, 0]
            if "yaw" not in self.memo or self.phase != "grasp":
                self.memo["yaw"] = self.wrist_yaw(_heading(thickness_axis), np.pi)
            return self.pick(handle, self.down(float(self.memo["yaw"])), above=0.06, depth=0.003)
        if self.phase.startswith("h_"):
            return self._hammer()
        rot = self.down(float(self.memo["yaw"]))
        if self.phase == "lift":
            target = np.asarray(self.memo["grasp"]) + [0.0, 0.0, self.LID_LIFT]
            if self.pos[2] > target[2] - 0.02:
                self._to("move_lid")
            return self.command(target, rot, CLOSE)
        if self.phase == "move_lid":
            target = np.array([*self.LID_PLACE, float(np.asarray(self.memo["grasp"])[2]) + self.LID_LIFT])
            if np.linalg.norm((target - self.pos)[:2]) < 0.01:
                self._to("lower_lid")
            return self.command(target, rot, CLOSE)
        if self.phase == "lower_lid":
            target = np.array([*self.LID_PLACE, self.LID_RELEASE_Z])
            if self.pos[2] < self.LID_RELEASE_Z + 0.005 or self.phase_steps > 40:
                self.memo["release"] = self.pos
                self._to("drop_lid")
            return self.command(target, rot, CLOSE, speed=self.SLOW)
        if self.phase == "drop_lid":
            return self.let_go(rot, 6, "h_approach")
        raise AssertionError(f"robot0 in unknown phase {self.phase!r}")

    def _hammer(self) -> np.ndarray:
        grasp_point = self.hammer.point(self.HAMMER_GRASP)
        if self.phase in ("h_approach", "h_descend"):  # fingers across the handle, and the turn that follows
            free_turn = np.pi / 2 - _heading(-self.hammer.axis())  # the free end to point at robot1 (+y)
            self.memo["yaw"], self.memo["offer_yaw"] = self.grasp_then_turn(
                _heading(self.hammer.axis()) + np.pi / 2, free_turn, self.offer_wrist
            )
        rot = self.down(float(self.memo["yaw"]))
        if self.phase in ("h_approach", "h_descend", "h_grasp"):  # over it at a height that clears the bin's walls
            return self.pick(
                grasp_point, rot, 0.0, 0.004, height=self.SAFE_Z, prefix="h_", reached=0.006, patience=60, then="h_lift"
            )
        if self.phase == "h_lift":
            target = np.array([*np.asarray(self.memo["grasp"])[:2], self.SAFE_Z])
            if self.pos[2] > self.SAFE_Z - 0.03:  # turn the free end toward robot1, as planned (less any slip)
                offer = self.hand_yaw + _wrap(np.pi / 2 - _heading(-self.hammer.axis()))
                self.memo["yaw"] = nearest_yaw(float(self.memo["offer_yaw"]), offer, 2 * np.pi)
                self._to("h_offer")
            return self.command(target, rot, CLOSE)
        if self.phase == "h_offer":
            turn = abs(_wrap(float(self.memo["yaw"]) - _yaw_of(self.rot)))
            if np.linalg.norm(self.ref_pos - self.HANDOVER) < 1e-3 and turn < 0.05 and self.phase_steps > 10:
                self.flags["offered"] = True
            if self.flags.get("taken"):
                self.memo["release"] = self.pos
                self._to("h_release")
            return self.command(self.HANDOVER, rot, CLOSE)
        if self.phase == "h_release":
            return self.let_go(rot, 8, "h_rise")
        if self.phase == "h_rise":  # straight up first: backing off along the handle would drag it by the head
            target = np.asarray(self.memo["release"]) + [0.0, 0.0, 0.10]
            if self.pos[2] > target[2] - 0.02:
                self.flags["clear"] = True
                self._to("h_retreat")
            return self.command(target, rot, OPEN, speed=self.SLOW)
        return self.command(np.array([0.0, -0.35, 1.15]), rot, OPEN, speed=self.SLOW)


class _TrashAndHammerArm(_TransportArm):
    """robot1: the trash into the trash bin, then the hammer from robot1's hand into the target bin."""

    CARRY_Z = 1.02  # height for the trash's trip (the bins' walls top out near 0.96)
    RETRIES = 3  # trash picks after the first, when a grasp missed or the cube slipped out
    OFF_CENTRE = 0.018  # m between the lifted cube's centre and the grip site (held 1.2 cm off, it stays; 2.5, not)
    WAIT = np.array([0.0, 0.25, 1.10])  # where the hand waits for the hammer
    HAMMER_GRASP = -0.07  # along the handle from its centre: toward the free end (at -0.1)
    HAMMER_MIDDLE = 0.03  # the hammer's middle, along the handle from its centre (the head makes it longer)
    PLACE_CLEARANCE = 0.05  # the hammer's middle above the target bin's floor when let go

    def __init__(self, env: RoboMimicEnv, flags: dict[str, bool]) -> None:
        super().__init__(env, 1, flags)
        self.hammer = _HammerView(self.sim)

    def _act(self) -> np.ndarray:
        transport = self.sim_env.transport
        if self.phase in ("approach", "descend", "grasp"):  # the trash cube, fingers square to its faces
            cube = transport.trash_pos
            cube_rot = np.array(self.sim.data.body_xmat[transport.trash_body_id]).reshape(3, 3)
            if "yaw" not in self.memo or self.phase != "grasp":
                self.memo["yaw"] = self.wrist_yaw(_yaw_of(cube_rot), np.pi / 2)
            # over the cube at a height that clears the bin's walls, then down
            return self.pick(cube, self.down(float(self.memo["yaw"])), 0.0, 0.0, height=self.CARRY_Z, patience=60)
        if self.phase.startswith("h_"):
            return self._hammer()
        rot = self.down(float(self.memo["yaw"]))
        if self.phase == "lift":
            grasp = np.asarray(self.memo["grasp"])
            target = np.array([*grasp[:2], self.CARRY_Z])
            if self.pos[2] > grasp[2] + 0.05:  # the cube stayed behind, or hangs off the pads (it slips out on the
                cube = transport.trash_pos  # carry): let it drop back into the bin and pick it again
                off_centre = np.linalg.norm((cube - self.pos)[:2]) > self.OFF_CENTRE
                if (cube[2] < grasp[2] + 0.02 or off_centre) and self.retry():
                    return self.command(target, rot, OPEN)
            if self.pos[2] > self.CARRY_Z - 0.03:
                self._to("carry")
            return self.command(target, rot, CLOSE)
        if self.phase == "carry":  # over the trash bin, then drop it in
            target = np.array([*transport.trash_bin_pos[:2], self.CARRY_Z])
            if np.linalg.norm((target - self.pos)[:2]) < 0.01:
                self.memo["release"] = self.pos
                self._to("drop")
            return self.command(target, rot, CLOSE)
        if self.phase == "drop":
            return self.let_go(rot, 6, "wait")
        if self.phase == "wait":  # once the drop has settled, the cube must be on the trash bin's floor
            if self.phase_steps == 20 and not transport.trash_in_trash_bin:
                self.retry()  # back to the approach, if retries are left (the command below is the same either way)
            elif self.flags.get("offered") and self.phase_steps > 20:
                self._to("h_approach")
            return self.command(self.WAIT, rot, OPEN)
        raise AssertionError(f"robot1 in unknown phase {self.phase!r}")

    def retry(self) -> bool:
        """Go back to picking the trash (``approach``), if retries are left; whether it does."""
        tries = int(self.memo.get("retries", 0))
        if tries >= self.RETRIES:
            return False
        self.memo["retries"] = tries + 1
        self._to("approach")
        return True

    def _hammer(self) -> np.ndarray:
        grasp_point = self.hammer.point(self.HAMMER_GRASP)
        if self.phase in ("h_approach", "h_descend"):
            self.memo["yaw"] = self.wrist_yaw(_heading(self.hammer.axis()) + np.pi / 2, np.pi)
        rot = self.down(float(self.memo["yaw"]))
        if self.phase in ("h_approach", "h_descend"):
            return self.pick(grasp_point, rot, 0.07, 0.002, prefix="h_", near=0.012, reached=0.006, patience=40)
        if self.phase == "h_grasp":
            if self.phase_steps >= 8:
                self.flags["taken"] = True
            if self.flags.get("clear"):
                self._to("h_carry")
            return self.command(np.asarray(self.memo["grasp"]), rot, CLOSE)
        if np.linalg.norm(self.pos - grasp_point) > 0.03 and self.phase in ("h_carry", "h_lower"):
            self._to("h_lost")  # dropped: stop here rather than chase a target that moves with the hand
        if self.phase == "h_lost":
            return self.command(self.ref_pos, rot, OPEN)
        middle = self.hammer.point(self.HAMMER_MIDDLE)
        floor = self.sim_env.transport.target_bin_pos
        over_bin = floor[:2] + (self.pos - middle)[:2]  # the hand where the hammer's middle is over the bin
        if self.phase == "h_carry":
            target = np.array([*over_bin, self.WAIT[2]])
            if np.linalg.norm(middle[:2] - floor[:2]) < 0.01 and np.linalg.norm(self.ref_pos - target) < 1e-3:
                self._to("h_lower")
            return self.command(target, rot, CLOSE)
        if self.phase == "h_lower":
            target = np.array([*over_bin, self.pos[2] + floor[2] + self.PLACE_CLEARANCE - 0.01 - middle[2]])
            if middle[2] < floor[2] + self.PLACE_CLEARANCE or self.phase_steps > 60:
                self.memo["release"] = self.pos
                self._to("h_release")
            return self.command(target, rot, CLOSE, speed=self.SLOW)
        if self.phase == "h_release":
            return self.let_go(rot, 8, "h_retreat")
        return self.command(np.asarray(self.memo["release"]) + [0.0, 0.0, 0.1], rot, OPEN, speed=self.SLOW)


class TransportExpert:
    """Transport: both arms' phase machines, joined by the handover flags; ``act`` gives the 14-dim action.

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Transport-v0"); obs, info = env.reset(seed=100000)
        >>> expert = TransportExpert(env.unwrapped)
        >>> expert.act().shape
        (14,)
    """

    def __init__(self, env: RoboMimicEnv) -> None:
        self.flags: dict[str, bool] = {}
        self.arms = (_LidAndHammerArm(env, self.flags), _TrashAndHammerArm(env, self.flags))

    def reset(self) -> None:
        """Start a new episode (call after ``env.reset``)."""
        self.flags.clear()
        for arm in self.arms:
            arm.reset()

    @property
    def phases(self) -> tuple[str, str]:
        """Each arm's current phase (robot0, robot1)."""
        return self.arms[0].phase, self.arms[1].phase

    def act(self) -> np.ndarray:
        """The next 14-dim action: robot0's OSC_POSE delta and gripper, then robot1's."""
        return np.concatenate([arm.act() for arm in self.arms])


def expert_episode(task: str, seed: int, max_steps: int | None = None, extra_steps: int = 10) -> dict:
    """One Transport episode of the scripted expert from reset seed ``seed`` (records as
    ``envs.robomimic_expert.expert_episode``)."""
    if task != "transport":
        raise ValueError(f"the two-arm expert plays transport, not {task!r}")
    return run_expert(task, TransportExpert, seed, max_steps, extra_steps)
