"""Franka Kitchen (the paper's long-horizon task) over gymnasium-robotics' ``FrankaKitchen-v1``, state only.

The simulation is gymnasium-robotics 1.4's ``KitchenEnv`` (MuJoCo bindings, no mujoco-py), a port of D4RL's and
relay-policy-learning's kitchen: a 9-DoF Franka (7 arm joints, 2 finger joints) in a kitchen, controlled at 12.5 Hz
(40 MuJoCo steps of 2 ms). Action: 9 numbers in [-1, 1], joint velocity targets (x 2 rad/s, then clipped to each
joint's velocity and position limits; the fingers' too), integrated into position targets from the last observed
joint positions, as D4RL does.

Tasks: by default the four of D4RL's ``kitchen-mixed`` set, ``microwave``, ``kettle``, ``bottom burner`` and
``light switch``, in any order; a task is done when its joints are within 0.3 (L2) of their goal, and stays done
(gymnasium-robotics' ``remove_task_when_completed``). Reward: ``1 / len(tasks)`` per task the step completes, so the
episode score (``TaskSpec.score``: the sum) is the fraction of the tasks done. ``info``: ``tasks_completed`` (in the
order they were done), ``completed`` (how many) and ``is_success`` (all of them). The paper's metric p1-p4, at least
1-4 tasks done, comes from ``completed`` (``kitchen_outcome``). Episodes end when every task is done
(``terminate_on_success``) and are truncated after 280 steps (Diffusion Policy's ``kitchen_lowdim`` horizon).

Observation (60 float32): Diffusion Policy's ``kitchen_lowdim`` layout, D4RL's kitchen observation:

====== =====================================================================================================
dims   content
====== =====================================================================================================
0-8    robot joint positions: arm joints 1-7 (rad), right and left finger (m); with gymnasium-robotics'
       observation noise (``robot_noise_ratio``, 0.01 x each joint's noise amplitude)
9-29   object joint positions (``object_noise_ratio`` noise, 0.0005 x amplitude): 9-12 the bottom right and
       bottom left burners (knob angle, then the burner's slide, each), 13-16 the top right and top left
       burners, 17 light switch (slide), 18 light (hinge), 19 slide cabinet, 20 left and 21 right hinge cabinet
       doors, 22 microwave door (rad), 23-25 kettle position (m), 26-29 kettle orientation (quaternion, w first)
30-59  the goal: D4RL's 30-dim goal vector, zero except the tasks' goal joint values at their indices above
       (+30): constant over episodes, as in D4RL
====== =====================================================================================================

Where it differs from Diffusion Policy's data: DP's kitchen demos are relay-policy-learning's human teleoperation
in the mujoco-py kitchen, whose 7-task env (``KitchenAllV0``) sets all seven goals in dims 30-59; here the goal
holds the chosen tasks only, and the MuJoCo model is gymnasium-robotics' re-made one (same joints, same indices).
Joint velocities are not in the observation, as in DP's.

Seeding: the scene starts in the same state every episode (D4RL's kitchen has no randomized start);
``reset(seed=s)`` seeds the observation noise (robot and objects), so seeds differ in what the policy sees and, through
the closed loop, in what it does. gymnasium-robotics is imported on construction, not with ``envs``.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .rendering import prepare_render
from .task_spec import TaskSpec

CONTROL_HZ = 12.5  # gymnasium-robotics FrankaRobot: frame_skip 40 x 2 ms
ACTION_RAD_PER_S = 2.0  # FrankaRobot scales an action of 1 to a joint velocity target of 2 rad/s
MAX_STEPS = 280  # Diffusion Policy's kitchen_lowdim runner
OBS_DIM = 60
ACT_DIM = 9
DEFAULT_TASKS: tuple[str, ...] = ("microwave", "kettle", "bottom burner", "light switch")  # D4RL kitchen-mixed
GOAL_OFFSET = 30  # the goal vector's place in the observation


@contextlib.contextmanager
def quiet_robotics() -> Iterator[None]:
    """Hold back what gymnasium-robotics' import prints and warns (a notice about its Adroit envs, printed to
    stderr); errors still raise."""
    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        yield


def _kitchen_module() -> Any:
    try:
        with quiet_robotics():
            from gymnasium_robotics.envs.franka_kitchen import kitchen_env
    except ImportError:
        raise ImportError('falcon/Kitchen-v0 needs gymnasium-robotics: pip install ".[kitchen]"') from None
    return kitchen_env


def goal_vector(tasks: tuple[str, ...]) -> np.ndarray:
    """D4RL's 30-dim kitchen goal: zero except each task's goal joint values at its joints' indices.

    >>> g = goal_vector(("microwave",))
    >>> g.shape, float(g[22]), float(np.abs(g).sum())
    ((30,), -0.75, 0.75)
    """
    kitchen = _kitchen_module()
    goal = np.zeros(GOAL_OFFSET)
    for task in tasks:
        goal[kitchen.OBS_ELEMENT_INDICES[task]] = kitchen.OBS_ELEMENT_GOALS[task]
    return goal


class KitchenEnv(gym.Env):
    """Franka Kitchen with the four ``kitchen-mixed`` tasks, Diffusion Policy's 60-dim observation and 9-dim
    joint-velocity actions (see the module docstring for the layout).

    ``sim`` is gymnasium-robotics' ``KitchenEnv`` (``sim.data``, ``sim.model``: the MuJoCo state, privileged
    information for the scripted expert).

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Kitchen-v0")
        >>> obs, info = env.reset(seed=100000)
        >>> obs.shape, obs.dtype, env.action_space.shape, info["completed"]
        ((60,), dtype('float32'), (9,), 0)
        >>> obs, reward, terminated, truncated, info = env.step(np.zeros(9, np.float32))
        >>> reward, info["tasks_completed"], info["is_success"]
        (0.0, [], False)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        tasks: tuple[str, ...] | list[str] = DEFAULT_TASKS,
        render_mode: str | None = None,
        *,
        terminate_on_success: bool = True,
        max_steps: int = MAX_STEPS,
        render_size: int = 256,
    ) -> None:
        prepare_render("Franka Kitchen", render_mode, render_size)
        if max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        kitchen = _kitchen_module()
        tasks = tuple(tasks)
        unknown = [t for t in tasks if t not in kitchen.OBS_ELEMENT_GOALS]
        if not tasks or unknown or len(set(tasks)) != len(tasks):
            raise ValueError(
                f"tasks must be distinct names from {sorted(kitchen.OBS_ELEMENT_GOALS)}, got {list(tasks)!r}"
            )
        self.tasks = tasks
        self.terminate_on_success = terminate_on_success
        self.max_steps = max_steps
        self.render_mode = render_mode
        render = (
            {} if render_mode is None else {"render_mode": render_mode, "width": render_size, "height": render_size}
        )
        with quiet_robotics():
            self._sim = kitchen.KitchenEnv(
                tasks_to_complete=list(tasks), terminate_on_tasks_completed=False, **render
            )  # fmt: skip
        self._goal = goal_vector(tasks)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACT_DIM,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float32)
        self._steps = 0
        self._done: list[str] = []

    @property
    def sim(self) -> Any:
        """gymnasium-robotics' ``KitchenEnv``: ``sim.data`` / ``sim.model`` are the MuJoCo state (for experts)."""
        return self._sim

    def _obs(self, raw: dict[str, Any]) -> np.ndarray:
        state = raw["observation"]  # robot qpos 9, robot qvel 9, object qpos 21, object qvel 21
        return np.concatenate([state[:9], state[18:39], self._goal]).astype(np.float32)

    def progress(self) -> dict[str, Any]:
        """The tasks done so far (in the order done), how many, and whether that is all of them (``info``)."""
        done = list(self._done)
        return {"tasks_completed": done, "completed": len(done), "is_success": len(done) == len(self.tasks)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))  # an unseeded reset continues this env's stream
        raw, _ = self._sim.reset(seed=int(seed))
        self._steps = 0
        self._done = []
        return self._obs(raw), self.progress()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACT_DIM,) or not np.isfinite(action).all():
            raise ValueError(f"Kitchen: action must be {ACT_DIM} finite numbers, got {action!r}")
        raw, _, _, _, info = self._sim.step(np.clip(action, -1.0, 1.0))
        new = [t for t in info["step_task_completions"] if t not in self._done]
        self._done += new
        self._steps += 1
        out = self.progress()
        terminated = self.terminate_on_success and out["is_success"]
        truncated = not terminated and self._steps >= self.max_steps
        return self._obs(raw), len(new) / len(self.tasks), terminated, truncated, out

    def render(self) -> np.ndarray | None:
        """The scene from gymnasium-robotics' default camera as [H, W, 3] uint8 with ``render_mode="rgb_array"``;
        None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        return np.ascontiguousarray(self._sim.render())

    def close(self) -> None:
        if getattr(self, "_sim", None) is not None:
            self._sim.close()
            self._sim = None


def kitchen_outcome(rewards: list[float], info: dict) -> dict:
    """The paper's p1-p4 (at least 1-4 tasks done), the tasks in the order they were done and the env step at which
    each was done (``task_steps``: when a policy is slow rather than stuck, these say so).

    ``rewards[i]`` is the reward of env step i (``rewards[0]``: before the first step), as ``falcon eval`` keeps
    them; a step that completes k tasks has the reward k / (number of tasks).

    >>> kitchen_outcome([0.0, 0.25, 0.0, 0.25], {"tasks_completed": ["kettle", "microwave"], "completed": 2})
    {'p1': True, 'p2': True, 'p3': False, 'p4': False, 'tasks': ['kettle', 'microwave'], 'task_steps': [1, 3]}
    >>> kitchen_outcome([0.0, 0.0, 0.5], {"tasks_completed": ["kettle", "microwave"], "completed": 2})["task_steps"]
    [2, 2]
    """
    n = int(info.get("completed", 0))
    total = sum(rewards)
    per_task = total / n if n and total > 0 else 1.0  # the reward one task adds
    steps = [i for i, r in enumerate(rewards) if r > 0 for _ in range(round(r / per_task))]
    return {
        **{f"p{k}": n >= k for k in range(1, len(DEFAULT_TASKS) + 1)},
        "tasks": list(info.get("tasks_completed", [])),
        "task_steps": steps,
    }


def tasks_done(rewards: list[float]) -> float:
    """The episode score: the fraction of the tasks done (the step rewards add up to it).

    >>> tasks_done([0.25, 0.0, 0.25])
    0.5
    """
    return float(sum(rewards))


TASK = TaskSpec(
    name="kitchen",
    env_id="falcon/Kitchen-v0",
    entry_point="envs.kitchen:KitchenEnv",
    obs_dim=OBS_DIM,
    action_dim=ACT_DIM,
    max_steps=MAX_STEPS,
    success_rule="p4: all four tasks done (microwave open, kettle on the top left burner, bottom burner on, "
    "light on); p1-p3: at least 1-3; score: the fraction done",
    # Diffusion Policy's runner ends an episode when all of its env's seven tasks are done, which its four-task
    # policies never reach: in the paper's protocol every episode runs the full 280 steps
    paper_env_kwargs={"terminate_on_success": False},
    expert="envs.kitchen_expert:expert_episode",
    expert_name="KitchenExpert (waypoints and IK, privileged state)",
    score=tasks_done,
    outcome=kitchen_outcome,
    success_name="p4",
    dp_tasks=("kitchen_lowdim",),
    paper={"ddpm": {"steps": 100, "speedup": 5.25}},  # the paper's transformer Diffusion Policy, DDPM-100
)
