"""A scripted Franka Kitchen expert with privileged state: the four kitchen-mixed tasks in sequence.

Each task is a short list of waypoints for the hand (the ``end_effector`` site): a position, an orientation and the
gripper (open or closed), most of them placed relative to the object's joint state read from MuJoCo. The arm follows
them by damped least-squares inverse kinematics on MuJoCo's site Jacobian (position and orientation, a posture
term in the null space), turned into the env's action: joint velocity targets, as a fraction of the 2 rad/s the
env scales them by over its 0.08 s step. A waypoint is reached when the hand is within its tolerance (or after its
step budget); the microwave door and the knob are moved along their own joint (the handle's arc, the knob's turn)
rather than a straight line.

Orientation convention (the site's axes as world vectors): ``z`` is the approach direction (from the palm to the
fingertips), ``y`` the line between the fingers, ``x = y x z``. At the start the hand points forward (+y) with the
fingers side by side along x.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from .demo_recorder import Perturbed, record_demo
from .kitchen import ACTION_RAD_PER_S, CONTROL_HZ, MAX_STEPS, KitchenEnv

STEP_RAD = ACTION_RAD_PER_S / CONTROL_HZ  # the joint travel an action of 1 asks for in one step (0.16 rad)
OPEN, CLOSED = 1.0, -1.0
PULL_TO = -1.0  # the microwave door angle (rad) the pull aims at; the task's goal is -0.75
DOOR_NORMAL = np.array([0.3, -0.96, 0.0]) / np.linalg.norm([0.3, -0.96, 0.0])  # the closed microwave door's outward
# normal (toward the robot)
REST = np.array([0.0, -1.1, 0.0, -2.4, 0.0, 1.6, 0.8])  # a comfortable arm posture for the null-space term


def frame(approach, fingers) -> np.ndarray:
    """The hand orientation with ``approach`` as its z axis and ``fingers`` (made orthogonal) as its y axis.

    >>> np.round(frame((0, 1, 0), (1, 0, 0)), 3).tolist()  # the start pose: forward, fingers along x
    [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """
    z = np.asarray(approach, float)
    z /= np.linalg.norm(z)
    y = np.asarray(fingers, float)
    y = y - z * (y @ z)
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


def flipped(rot: np.ndarray) -> np.ndarray:
    """``rot`` turned half a turn about its own approach (z) axis: the same grasp, the gripper being symmetric."""
    return rot * np.array([-1.0, -1.0, 1.0])


def rot_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the world's vertical axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_axis(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about a unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


class ArmIK:
    """The hand's pose from MuJoCo, inverse kinematics on a scratch copy of the state, and a joint servo.

    Each call solves damped least squares for the joint positions that put the hand at a target a bounded step from
    where it is (a few Gauss-Newton iterations on MuJoCo's site Jacobian, a posture term in the null space), then
    drives the joints there: the env's position actuators sag under gravity, so the command adds MuJoCo's bias force
    over the actuator gain (a feed-forward).
    """

    def __init__(self, sim: Any) -> None:
        import mujoco

        self.mj = mujoco
        self.model, self.data = sim.model, sim.data
        self.scratch = mujoco.MjData(self.model)
        self.site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
        self.jacp = np.zeros((3, self.model.nv))
        self.jacr = np.zeros((3, self.model.nv))
        self.kp = self.model.actuator_gainprm[:7, 0].copy()
        bounds = sim.robot_env.robot_pos_bound[:7]
        self.low, self.high = bounds[:, 0] + 0.02, bounds[:, 1] - 0.02

    @property
    def pos(self) -> np.ndarray:
        return self.data.site_xpos[self.site].copy()

    @property
    def rot(self) -> np.ndarray:
        return self.data.site_xmat[self.site].reshape(3, 3).copy()

    @staticmethod
    def _errors(pos: np.ndarray, rot: np.ndarray, cur_pos: np.ndarray, cur_rot: np.ndarray):
        rot_err = 0.5 * sum(np.cross(cur_rot[:, i], rot[:, i]) for i in range(3))
        return pos - cur_pos, rot_err

    def errors(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position error (m) and orientation error (axis x angle, rad) from the hand to the target (or to the
        target turned half a turn about its approach axis, whichever is nearer: the gripper is symmetric)."""
        return self._errors(pos, self.nearer(rot), self.pos, self.rot)

    def nearer(self, rot: np.ndarray, cur: np.ndarray | None = None) -> np.ndarray:
        """``rot`` or ``rot`` half a turn about its own z axis, whichever is closer to ``cur`` (the hand's)."""
        cur = self.rot if cur is None else cur
        other = flipped(rot)
        return rot if np.trace(cur.T @ rot) >= np.trace(cur.T @ other) else other

    def margin(self, q: np.ndarray) -> float:
        """The smallest distance (rad) from the arm joints ``q`` to the limits the IK keeps to (0.02 rad inside the
        env's position bounds)."""
        return float(np.minimum(q - self.low, self.high - q).min())

    def configuration(
        self, pos: np.ndarray, rot: np.ndarray, tries: int = 40, seed: int = 0, margin: float = 0.0
    ) -> np.ndarray:
        """Arm joint positions for the pose, the nearest to the current ones among IK solutions from the current
        configuration and ``tries`` random ones (both gripper flips): for moves too large to make in a line.

        With ``margin`` > 0 the nearest among the solutions at least ``margin`` rad inside every joint limit is
        taken when there is one (the random starts go on until one is found), else the nearest of all: a hand that
        works next to a limit (a wrist turning a knob) leaves a policy imitating it no room to overshoot."""
        rng = np.random.default_rng(seed)
        q_now = self.data.qpos[:7].copy()
        # best: the nearest solution; inside: the nearest at least `margin` inside the limits (with margin 0 every
        # solution, `solve` clipping to the limits, so then the two are the same)
        best, best_cost, inside, inside_cost = None, np.inf, None, np.inf
        starts = [q_now] + [rng.uniform(self.low, self.high) for _ in range(tries)]
        for i, q0 in enumerate(starts):
            if inside is not None and i >= 8:
                break  # a handful of restarts once a solution inside the margin is known
            for target in (rot, flipped(rot)):
                q = self.solve(pos, target, iters=40, start=q0)
                self.scratch.qpos[:7] = q
                self.mj.mj_kinematics(self.model, self.scratch)
                e_p, e_r = self._errors(
                    pos, target, self.scratch.site_xpos[self.site], self.scratch.site_xmat[self.site].reshape(3, 3)
                )
                if np.linalg.norm(e_p) < 0.005 and np.linalg.norm(e_r) < 0.02:
                    cost = np.abs(q - q_now).max()
                    if cost < best_cost:
                        best, best_cost = q, cost
                    if cost < inside_cost and self.margin(q) >= margin:
                        inside, inside_cost = q, cost
        if best is None:
            raise RuntimeError(f"no arm configuration reaches {np.round(pos, 3).tolist()}")
        return inside if inside is not None else best

    def solve(self, pos: np.ndarray, rot: np.ndarray, iters: int = 8, start: np.ndarray | None = None) -> np.ndarray:
        """Arm joint positions that put the hand at (``pos``, ``rot``), from the current ones (or ``start``)."""
        d = self.scratch
        d.qpos[:] = self.data.qpos
        if start is not None:
            d.qpos[:7] = start
        lam = 0.03
        for _ in range(iters):
            self.mj.mj_kinematics(self.model, d)
            self.mj.mj_comPos(self.model, d)
            cur_pos = d.site_xpos[self.site].copy()
            cur_rot = d.site_xmat[self.site].reshape(3, 3)
            e_p, e_r = self._errors(pos, rot, cur_pos, cur_rot)
            self.mj.mj_jacSite(self.model, d, self.jacp, self.jacr, self.site)
            jac = np.vstack([self.jacp[:, :7], self.jacr[:, :7]])
            pinv = jac.T @ np.linalg.inv(jac @ jac.T + lam**2 * np.eye(6))  # damped pseudo-inverse
            dq = pinv @ np.concatenate([e_p, e_r]) + (np.eye(7) - pinv @ jac) @ (0.1 * (REST - d.qpos[:7]))
            d.qpos[:7] = np.clip(d.qpos[:7] + dq, self.low, self.high)  # the env clips its targets there too
        return d.qpos[:7].copy()

    def action(
        self, pos: np.ndarray, rot: np.ndarray, grip: float, max_lin: float = 0.04, max_rot: float = 0.2
    ) -> np.ndarray:
        """The env action moving the hand toward (``pos``, ``rot``) by at most ``max_lin`` m and ``max_rot`` rad."""
        rot = self.nearer(rot)
        e_p, e_r = self.errors(pos, rot)
        n = np.linalg.norm(e_p)
        step_pos = self.pos + (e_p * min(1.0, max_lin / n) if n > 0 else 0.0)
        n = np.linalg.norm(e_r)
        step_rot = rot if n <= max_rot else rot_axis(e_r, max_rot) @ self.rot
        return self.servo(self.solve(step_pos, step_rot), grip)

    def servo(self, q_star: np.ndarray, grip: float, max_step: float = 1.0, line: bool = False) -> np.ndarray:
        """The env action driving the arm joints toward ``q_star`` (at most ``max_step`` rad per step).

        With ``line`` the joints move together along the straight line to ``q_star`` (the step scaled down as a
        whole, not clipped joint by joint): no joint runs ahead of the others, so the commanded steps of a long move
        stay between its two end configurations, inside the joint limits when both ends are."""
        err = q_star - self.data.qpos[:7]
        if line:
            err = err * min(1.0, max_step / max(np.abs(err).max(), 1e-9))
        else:
            err = np.clip(err, -max_step, max_step)
        # the position actuators (force kp x (target - q)) sag under gravity: aim past the target by the offset
        # that holds the arm there, MuJoCo's bias force over the actuator's gain
        sag = self.data.qfrc_bias[:7] / self.kp
        act = np.empty(9)
        act[:7] = np.clip((err + sag) / STEP_RAD, -1.0, 1.0)
        act[7:] = grip
        return act


@dataclass
class Waypoint:
    """A hand target: where, how oriented, the gripper, when it counts as reached and how long to try."""

    pos: Callable[[], np.ndarray]
    rot: Callable[[], np.ndarray]
    grip: float
    tol: float = 0.01
    steps: int = 40
    max_lin: float = 0.04
    hold: int = 0  # steps to stay once reached (the gripper closing)
    joint: bool = False  # get there in joint space (a configuration found by IK): for the long moves
    margin: float = 0.0  # with joint: prefer a configuration this far (rad) inside every joint limit


def _site(sim: Any, name: str) -> np.ndarray:
    import mujoco

    return sim.data.site_xpos[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, name)].copy()


def microwave_plan(sim: Any) -> list[Waypoint]:
    """Grip the door's vertical handle from the front and swing it open along the handle's arc about the hinge."""
    import mujoco

    door = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "microdoorroot")
    hinge = sim.data.xpos[door].copy()  # the door body's origin is on the hinge axis
    handle0 = _site(sim, "microhandle_site")
    radial = handle0[:2] - hinge[:2]
    normal = DOOR_NORMAL
    # facing the closed door, the fingers along it; the hand keeps this orientation through the pull (the round bar
    # turns in the closed fingers): a hand turning with the door runs the wrist (joint 6) into its lower limit near
    # -0.58 rad, where the bar slips out, 0.17 rad short of the task's -0.75 (done within 0.3 of it: the demos had no
    # margin). Aimed at -1.0, the door goes past -0.75.
    grip = frame(-normal, (-normal[1], normal[0], 0.0))

    def handle_at(angle: float) -> np.ndarray:
        r = rot_z(angle)[:2, :2] @ radial
        return np.array([hinge[0] + r[0], hinge[1] + r[1], handle0[2]])

    def at(angle: float, back: float) -> Callable[[], np.ndarray]:
        return lambda: handle_at(angle) + (rot_z(angle) @ normal) * back

    plan = [
        Waypoint(at(0.0, 0.12), lambda: grip, OPEN, tol=0.02, steps=50, joint=True),
        Waypoint(at(0.0, 0.0), lambda: grip, OPEN, tol=0.008, steps=15, max_lin=0.03),
        Waypoint(at(0.0, 0.0), lambda: grip, CLOSED, tol=1.0, steps=6, hold=6),
    ]
    for angle in np.linspace(-0.14, PULL_TO, 7):  # along the handle's arc about the hinge
        plan.append(Waypoint(at(angle, 0.0), lambda: grip, CLOSED, tol=0.015, steps=8, max_lin=0.04))
    plan.append(Waypoint(at(PULL_TO, 0.0), lambda: grip, OPEN, tol=1.0, steps=2, hold=2))
    plan.append(Waypoint(at(PULL_TO, 0.08), lambda: grip, OPEN, tol=0.03, steps=5))
    return plan


def kettle_plan(sim: Any) -> list[Waypoint]:
    """Grip the kettle's handle bar from above, lift it, carry it to the top left burner and set it down."""
    import mujoco

    handle = _site(sim, "kettle_site")
    body = sim.data.xpos[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "kettle")].copy()
    # toward the task's goal (the top left burner, y 0.75), as far as y 0.58: the task counts within 0.3 of its goal
    # and further on the wrist would meet the knob panel above the stove
    goal = np.array([-0.24, 0.58, body[2]])
    down = frame((0, 0, -1), (0, 1, 0))  # pointing down, the fingers across the bar (which runs along x)
    carry = goal + (handle - body) + [0, 0, 0.06]
    place = goal + (handle - body) + [0, 0, 0.01]
    return [
        Waypoint(lambda: handle + [0, 0, 0.06], lambda: down, OPEN, tol=0.02, steps=50, joint=True),
        Waypoint(lambda: handle + [0, 0, 0.005], lambda: down, OPEN, tol=0.012, steps=15, max_lin=0.04),
        Waypoint(lambda: handle + [0, 0, 0.005], lambda: down, CLOSED, tol=1.0, steps=6, hold=6),
        Waypoint(lambda: handle + [0, 0, 0.06], lambda: down, CLOSED, tol=0.015, steps=15, max_lin=0.02),
        Waypoint(lambda: carry, lambda: down, CLOSED, tol=0.015, steps=20, max_lin=0.04),
        Waypoint(lambda: place, lambda: down, CLOSED, tol=0.01, steps=15, max_lin=0.015),
        Waypoint(lambda: place, lambda: down, OPEN, tol=1.0, steps=4, hold=4),
        Waypoint(lambda: place + [0, 0, 0.08], lambda: down, OPEN, tol=0.03, steps=5),
    ]


def burner_plan(sim: Any) -> list[Waypoint]:
    """Grip the bottom left knob's bar from the front and turn it a little over the task's 0.88 rad.

    The approach is a joint move to a configuration 0.5 rad inside every joint limit: the nearest one, from where the
    kettle leaves the arm, turns the knob with the wrist (joint 5) at its limit."""
    knob = _site(sim, "knob2_site")
    front = knob + [0, -0.03, 0]  # the fingertips stop short of the knob's disc
    fwd = frame((0, 1, 0), (1, 0, 0))

    def turned(angle: float) -> np.ndarray:
        return rot_axis((0, 1, 0), angle) @ fwd  # the knob turns negative about -y: positive about +y

    plan = [
        Waypoint(lambda: front + [0, -0.06, 0], lambda: fwd, OPEN, tol=0.02, steps=45, joint=True, margin=0.5),
        Waypoint(lambda: front, lambda: fwd, OPEN, tol=0.008, steps=12, max_lin=0.03),
        Waypoint(lambda: front, lambda: fwd, CLOSED, tol=1.0, steps=5, hold=5),
    ]
    for angle in np.linspace(0.25, 1.1, 4):
        plan.append(Waypoint(lambda: front, lambda a=angle: turned(a), CLOSED, tol=0.01, steps=8))
    plan.append(Waypoint(lambda: front, lambda: turned(1.1), OPEN, tol=1.0, steps=3, hold=3))
    plan.append(Waypoint(lambda: front + [0, -0.06, 0], lambda: turned(1.1), OPEN, tol=0.02, steps=5))
    return plan


def light_plan(sim: Any) -> list[Waypoint]:
    """Push the light switch's lever sideways (-x) with the closed fingers, from beside its tip."""
    tip = _site(sim, "light_site")
    side = frame((0, 1, 0), (0, 0, 1))  # forward, the closed fingers one above the other: a tall face to push with
    start = np.array([tip[0] + 0.05, tip[1] - 0.02, tip[2]])
    return [
        Waypoint(lambda: start + [0, -0.06, 0], lambda: side, CLOSED, tol=0.02, steps=45, joint=True),
        Waypoint(lambda: start, lambda: side, CLOSED, tol=0.01, steps=10, max_lin=0.03),
        # the lever's joint has friction (1 N m) and the fingers slip along it: aim well past it (0.15 m) so the
        # servo pushes hard and long enough, also when DART noise slows the push (0.10 m fell short then)
        Waypoint(lambda: start + [-0.15, 0, 0], lambda: side, CLOSED, tol=0.01, steps=22, max_lin=0.08),
        Waypoint(lambda: start + [-0.15, -0.06, 0], lambda: side, CLOSED, tol=0.02, steps=5),
    ]


PLANS = {"microwave": microwave_plan, "kettle": kettle_plan, "bottom burner": burner_plan, "light switch": light_plan}


def plan_actions(ik: ArmIK, plan: list[Waypoint]) -> Iterator[np.ndarray]:
    """The actions that follow the waypoints, one per env step (the caller steps the env between them), each
    waypoint until reached (then ``hold`` steps) or out of steps."""
    for wp in plan:
        held = 0
        q_goal = ik.configuration(wp.pos(), wp.rot(), margin=wp.margin) if wp.joint else None
        for _ in range(wp.steps):
            pos, rot = wp.pos(), wp.rot()
            e_p, e_r = ik.errors(pos, rot)
            if np.linalg.norm(e_p) < wp.tol and np.linalg.norm(e_r) < 0.1:
                held += 1
                if held > wp.hold:
                    break
            if q_goal is not None and np.abs(q_goal - ik.data.qpos[:7]).max() > 0.05:
                yield ik.servo(q_goal, wp.grip, max_step=STEP_RAD, line=True)
            else:
                yield ik.action(pos, rot, wp.grip, wp.max_lin)


# the order the expert does them in: fewest long arm moves (the microwave needs the arm leaning far forward)
EXPERT_ORDER: tuple[str, ...] = ("kettle", "bottom burner", "light switch", "microwave")


class KitchenExpert:
    """The scripted expert for one episode: ``act()`` gives the next action from the current MuJoCo state.

    Each task's waypoints are placed when the expert reaches that task (from where its object is then); once every
    task's plan is done the arm holds still.
    """

    def __init__(self, env: KitchenEnv, order: tuple[str, ...] | None = None) -> None:
        self.env = env
        self.ik = ArmIK(env.sim)
        tasks = order or tuple(t for t in EXPERT_ORDER if t in env.tasks) + tuple(
            t for t in env.tasks if t not in EXPERT_ORDER
        )
        unknown = [t for t in tasks if t not in PLANS]
        if unknown:
            raise ValueError(f"the kitchen expert has no plan for {unknown}; it does {sorted(PLANS)}")
        self._actions = self._run(tasks)

    def _run(self, tasks: tuple[str, ...]) -> Iterator[np.ndarray]:
        for task in tasks:
            yield from plan_actions(self.ik, PLANS[task](self.env.sim))
        while True:  # hold the last pose
            yield self.ik.servo(self.ik.data.qpos[:7].copy(), CLOSED)

    def act(self) -> np.ndarray:
        """The next action (float32, in [-1, 1])."""
        return next(self._actions).astype(np.float32)


def expert_episode(
    seed: int, max_steps: int | None = None, extra_steps: int = 10, noise: float = 0.0, noise_prob: float = 0.3
) -> dict:
    """One expert episode of the four kitchen-mixed tasks from ``reset(seed)``; its records.

    The episode ends ``extra_steps`` after all four tasks are done (short demos) or at ``max_steps`` (default: the
    task's 280). With ``noise`` > 0 the executed action is perturbed on ``noise_prob`` of the steps (``Perturbed``);
    the expert, which reads the state every step, corrects, and the demo shows the correction. Records, one row per
    env step with the observation before the action: ``obs`` [T, 60] and ``action`` [T, 9] (float32, the expert's);
    outcome: ``success`` (all four), ``completed`` and ``tasks`` (in the order done), ``max_reward``,
    ``final_reward``, ``steps``, ``first_success`` (the step count when the last task was done, or -1).
    """
    max_steps = MAX_STEPS if max_steps is None else max_steps
    kitchen = KitchenEnv(terminate_on_success=False, max_steps=max_steps)  # step on after success
    env = Perturbed(kitchen, noise, noise_prob, seed) if noise > 0 else kitchen
    try:
        obs, _ = env.reset(seed=seed)
        expert = KitchenExpert(kitchen)
        out = record_demo(env, obs, expert.act, seed, max_steps, extra_steps)
        done = kitchen.progress()
        return {**out, "completed": done["completed"], "tasks": done["tasks_completed"]}
    finally:
        env.close()
