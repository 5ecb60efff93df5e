"""RoboMimic tasks (Lift, Can, Square, Transport, ToolHang) as Gymnasium envs over robosuite 1.5.2, state only.

State observations (no cameras in them; ``render_mode="rgb_array"`` renders offscreen: ``envs.rendering``), Panda
arms at 20 Hz under robosuite's default controller (OSC_POSE delta: 7 numbers in [-1, 1] per arm, position,
axis-angle, gripper). The observation is Diffusion Policy's robomimic
low-dim vector (docs/envs.md section 3): the ``object`` state, then ``robot0_eef_pos``, ``robot0_eef_quat``
(xyzw), ``robot0_gripper_qpos`` (and the robot1 triple for Transport). The object state is assembled from
robosuite's named observables in the order of the robomimic datasets (per object: pos, quat, pose relative to
the hand), which robosuite 1.5 no longer uses in its own ``object-state``. Reward: robosuite's sparse reward
(1 on success); ``info["is_success"]``, and for Transport and ToolHang ``info["milestones"]``: the sub-goals reached
so far (``p1`` in ``falcon eval``). Episodes are not ended on success unless ``terminate_on_success``.

Seeding (docs/envs.md section 4): ``reset(seed=s)`` seeds numpy's global RNG and hands one
``np.random.default_rng(s)`` to robosuite's env, its placement initializer and every sub-sampler, so the
same seed gives the same scene whatever ran before. robosuite is imported on construction, not with ``envs``.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .rendering import prepare_render
from .task_spec import TaskSpec

CONTROL_HZ = 20


@dataclass(frozen=True)
class SuiteTask:
    """One RoboMimic task as robosuite builds it: the robosuite env, its robomimic obs layout, the runner's episode
    length, whether it has two arms, and its milestones: robosuite's boolean observables for the sub-goals that
    success needs (all at once), which ``info["milestones"]`` latches so that an episode that fails says how far it
    got."""

    env_name: str
    object_keys: tuple[str, ...]
    obs_dim: int
    max_steps: int
    two_arm: bool = False
    milestones: tuple[str, ...] = ()


def _obj_keys(*names: str) -> tuple[str, ...]:
    """robomimic's per-object layout: pos, quat, then position and quaternion relative to robot0's hand."""
    return tuple(
        k for n in names for k in (f"{n}_pos", f"{n}_quat", f"{n}_to_robot0_eef_pos", f"{n}_to_robot0_eef_quat")
    )


SUITE_TASKS: dict[str, SuiteTask] = {
    "lift": SuiteTask("Lift", ("cube_pos", "cube_quat", "gripper_to_cube_pos"), 19, 400),
    "can": SuiteTask("PickPlaceCan", _obj_keys("Can"), 23, 400),
    "square": SuiteTask("NutAssemblySquare", _obj_keys("SquareNut"), 23, 400),
    "transport": SuiteTask(
        "TwoArmTransport",
        (
            "payload_pos",
            "payload_quat",
            "trash_pos",
            "trash_quat",
            "lid_handle_pos",
            "lid_handle_quat",
            "target_bin_pos",
            "trash_bin_pos",
            "gripper0_to_payload",
            "gripper0_to_lid_handle",
            "gripper1_to_payload",
            "gripper1_to_trash",
            "payload_in_target_bin",
            "trash_in_trash_bin",
        ),  # fmt: skip
        59,
        700,
        two_arm=True,
        milestones=("trash_in_trash_bin", "payload_in_target_bin"),
    ),
    "tool_hang": SuiteTask(
        "ToolHang",
        (*_obj_keys("base", "frame", "tool"), "frame_is_assembled", "tool_on_frame"),
        53,
        700,
        milestones=("frame_is_assembled",),
    ),
}
ROBOT_KEYS = ("eef_pos", "eef_quat", "gripper_qpos")


class _DropBelowError(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


@contextlib.contextmanager
def quiet_robosuite() -> Iterator[None]:
    """Hold back robosuite's import/construction chatter (macro-file, robosuite_models and mink warnings, controller
    info lines) and Python warnings; errors still show. The filter is removed afterwards."""
    logger = logging.getLogger("robosuite_logs")
    flt = _DropBelowError()
    logger.addFilter(flt)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.removeFilter(flt)


def _set_rng(sampler: Any, rng: np.random.Generator) -> None:
    """Give ``sampler`` and all its sub-samplers the generator ``rng`` (robosuite keeps one per sampler)."""
    sampler.rng = rng
    for sub in getattr(sampler, "samplers", {}).values():
        _set_rng(sub, rng)


class RoboMimicEnv(gym.Env):
    """A RoboMimic task on robosuite 1.5.2 with Diffusion Policy's low-dim observation and delta actions.

    ``task`` is one of ``lift``, ``can``, ``square``, ``transport``, ``tool_hang`` (obs dims 19/23/23/59/53;
    actions 7, 14 for Transport). ``sim_env`` is the underlying robosuite env (privileged state for experts).

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/Lift-v0")
        >>> obs, info = env.reset(seed=100000)
        >>> obs.shape, env.action_space.shape
        ((19,), (7,))
        >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        >>> info["is_success"]
        False
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "lift",
        terminate_on_success: bool = False,
        render_mode: str | None = None,
        render_size: int = 256,
        render_camera: str = "agentview",
    ) -> None:
        prepare_render(f"RoboMimic {task}", render_mode, render_size)
        self.render_mode, self.render_size, self.render_camera = render_mode, render_size, render_camera
        if task not in SUITE_TASKS:
            raise ValueError(f"unknown RoboMimic task {task!r}; choose from {sorted(SUITE_TASKS)}")
        self.task, self.task_spec = task, SUITE_TASKS[task]
        self.terminate_on_success = terminate_on_success
        with quiet_robosuite():
            import robosuite

            kwargs: dict[str, Any] = {"robots": "Panda"}
            if self.task_spec.two_arm:
                kwargs = {"robots": ["Panda", "Panda"], "env_configuration": "opposed"}
            self._env = robosuite.make(
                self.task_spec.env_name,
                **kwargs,
                has_renderer=False,
                has_offscreen_renderer=render_mode is not None,  # an offscreen GL context only when rendering
                use_camera_obs=False,
                use_object_obs=True,
                reward_shaping=False,
                reward_scale=1.0,
                control_freq=CONTROL_HZ,
                horizon=self.task_spec.max_steps,
                ignore_done=True,
                hard_reset=False,
                seed=0,  # construction draws (e.g. Lift's cube size) are the same in every instance
            )
        if render_mode is not None:
            sim = self._env.sim
            cameras = [sim.model.camera_id2name(i) for i in range(sim.model.ncam)]
            if render_camera not in cameras:
                raise ValueError(f"{task} has no camera {render_camera!r}; its cameras: {cameras}")
        self._robots = ("robot0", "robot1") if self.task_spec.two_arm else ("robot0",)
        act_dim = int(self._env.action_dim)
        if act_dim != 7 * len(self._robots):
            raise RuntimeError(
                f"{self.task_spec.env_name}: expected {7 * len(self._robots)} action dims, got {act_dim}"
            )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.task_spec.obs_dim,), dtype=np.float32)
        self._rng: np.random.Generator | None = None
        self._raw: dict[str, np.ndarray] = {}
        self._reached: dict[str, int] = {}  # the milestones held since the reset: the env step each first held

    @property
    def sim_env(self) -> Any:
        """The robosuite env (``sim_env.sim`` is the MuJoCo sim): privileged state for scripted experts."""
        return self._env

    @property
    def raw_obs(self) -> dict[str, np.ndarray]:
        """robosuite's full observation dict from the last reset/step (e.g. ``robot0_eef_quat_site``)."""
        return self._raw

    @property
    def max_steps(self) -> int:
        """The robomimic runner's episode length for this task (ph datasets)."""
        return self.task_spec.max_steps

    def flat_obs(self, raw: dict[str, np.ndarray]) -> np.ndarray:
        """robomimic low-dim vector from robosuite's observation dict."""
        keys = list(self.task_spec.object_keys) + [f"{r}_{k}" for r in self._robots for k in ROBOT_KEYS]
        obs = np.concatenate([np.atleast_1d(np.asarray(raw[k], dtype=np.float64)) for k in keys]).astype(np.float32)
        if obs.shape != (self.task_spec.obs_dim,):
            raise RuntimeError(f"{self.task}: observation has {obs.shape[0]} dims, expected {self.task_spec.obs_dim}")
        return obs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            np.random.seed(seed)
            self._rng = np.random.default_rng(seed)
        elif self._rng is None:
            self._rng = np.random.default_rng(int(self.np_random.integers(2**32)))
        self._env.rng = self._rng
        if getattr(self._env, "placement_initializer", None) is not None:
            _set_rng(self._env.placement_initializer, self._rng)
        self._raw = self._env.reset()
        self._reached = {}
        return self.flat_obs(self._raw), self._info(bool(self._env._check_success()))

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape or not np.isfinite(action).all():
            raise ValueError(f"{self.task}: action must be {self.action_space.shape[0]} finite numbers, got {action!r}")
        self._raw, reward, _, _ = self._env.step(np.clip(action, -1.0, 1.0))
        success = bool(self._env._check_success())
        terminated = self.terminate_on_success and success
        return self.flat_obs(self._raw), float(reward), terminated, False, self._info(success)

    def _info(self, success: bool) -> dict[str, Any]:
        """``is_success``; for tasks with milestones also ``milestones``: those held at any step since the reset,
        in the order first reached (a milestone undone later stays in the list), and ``milestone_steps``: the env
        step each was first held at (0 = the reset), so that a failed episode says when it got there as well: a
        sub-goal reached late leaves the next phase little of the horizon."""
        if not self.task_spec.milestones:
            return {"is_success": success}
        for key in self.task_spec.milestones:
            if key not in self._reached and bool(np.asarray(self._raw[key]).any()):
                self._reached[key] = int(self._env.timestep)  # robosuite's count of steps since the reset
        return {"is_success": success, "milestones": list(self._reached), "milestone_steps": dict(self._reached)}

    def render(self) -> np.ndarray | None:
        """The scene from ``render_camera`` (robosuite's ``agentview`` by default) as [H, W, 3] uint8, with
        ``render_mode="rgb_array"``; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        size = self.render_size
        img = self._env.sim.render(width=size, height=size, camera_name=self.render_camera)
        return np.ascontiguousarray(img[::-1])  # MuJoCo's offscreen buffer is bottom-up

    def close(self) -> None:
        if getattr(self, "_env", None) is not None:
            self._env.close()


# the paper's Table 3 (ph datasets): NFE speedup of X + Falcon over X; Transport and ToolHang: DDPM only
_PAPER = {
    "lift": {"ddpm": 7.78, "ddim": 2.13, "dpmsolver++": 2.48},
    "can": {"ddpm": 2.84, "ddim": 2.45, "dpmsolver++": 1.09},
    "square": {"ddpm": 2.70, "ddim": 2.15, "dpmsolver++": 1.11},
    "transport": {"ddpm": 2.14},
    "tool_hang": {"ddpm": 2.86},
}
_PAPER_STEPS = {"ddpm": 100, "ddim": 16, "dpmsolver++": 16}
# the scripted experts (privileged state), module:function
_EXPERTS = {
    "lift": "envs.robomimic_expert:expert_episode",
    "can": "envs.robomimic_expert:expert_episode",
    "square": "envs.robomimic_expert:expert_episode",
    "transport": "envs.transport_expert:expert_episode",
    "tool_hang": "envs.tool_hang_expert:expert_episode",
}
_ENV_IDS = {"lift": "Lift", "can": "Can", "square": "Square", "transport": "Transport", "tool_hang": "ToolHang"}


def milestone_outcome(rewards: list[float], info: dict) -> dict:
    """``p1``: at least one of the task's milestones (sub-goals) held at some step, so that a policy that fails
    says whether it got anywhere; ``milestones``: those reached, in order (``info["milestones"]`` at the end);
    ``milestone_steps``: the env step each was first held at.

    >>> info = {"is_success": False, "milestones": ["frame_is_assembled"]}
    >>> info["milestone_steps"] = {"frame_is_assembled": 250}
    >>> milestone_outcome([0.0, 0.0], info)
    {'p1': True, 'milestones': ['frame_is_assembled'], 'milestone_steps': {'frame_is_assembled': 250}}
    >>> milestone_outcome([0.0], {"is_success": False, "milestones": [], "milestone_steps": {}})["p1"]
    False
    """
    reached = list(info.get("milestones", []))
    return {"p1": bool(reached), "milestones": reached, "milestone_steps": dict(info.get("milestone_steps", {}))}


def _success_rule(suite: SuiteTask) -> str:
    rule = "robosuite's task check (reward 1); score: max reward"
    if suite.milestones:
        rule += f"; p1: {' or '.join(suite.milestones)} held at some step"
    return rule


def _task(name: str) -> TaskSpec:
    suite = SUITE_TASKS[name]
    return TaskSpec(
        name=name,
        env_id=f"falcon/{_ENV_IDS[name]}-v0",
        entry_point="envs.robomimic:RoboMimicEnv",
        obs_dim=suite.obs_dim,
        action_dim=14 if suite.two_arm else 7,
        max_steps=suite.max_steps,
        success_rule=_success_rule(suite),
        # the score is the max reward, which cannot change after success: ending there saves time
        env_kwargs={"terminate_on_success": True},
        paper_env_kwargs={"terminate_on_success": False},  # DP's runner: robomimic envs are never done
        register_kwargs={"task": name},
        expert=_EXPERTS.get(name),
        expert_args=(name,),
        outcome=milestone_outcome if suite.milestones else None,
        expert_name=f"{_ENV_IDS[name]}Expert ({'two-arm, ' if suite.two_arm else ''}phase-based, privileged state)",
        dp_tasks=(f"{name}_lowdim",),
        paper={s: {"steps": _PAPER_STEPS[s], "speedup": v} for s, v in _PAPER[name].items()},
    )


TASKS: dict[str, TaskSpec] = {name: _task(name) for name in SUITE_TASKS}
