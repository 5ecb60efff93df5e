"""MetaWorld v3 tasks (metaworld 3.1.1, MuJoCo) as single-task Gymnasium envs, state only.

The env is built the way metaworld 3 documents it, ``gymnasium.make("Meta-World/MT1", env_name=task, seed=0)``,
which registers the task, checks its name and applies MT1's settings (goal position visible in the observation).
It is then stepped directly on metaworld's ``SawyerXYZEnv`` below MT1's wrapper stack, because that stack does
not reproduce episodes: its task-select wrapper picks one of 50 fixed goal/object variations with an RNG that
``reset(seed=...)`` never reaches (metaworld ignores the reset seed), and its observation space is the stale
goal-hidden one.

Observation: metaworld's 39 numbers as float32: hand xyz, gripper opening (0..1), up to two objects' pos + quat
(14, zero-padded), the same 18 from the previous step (frame stacking), goal xyz. Action: 4 numbers in [-1, 1],
hand xyz delta (1 cm per unit per step) and gripper effort; control at 80 Hz (5 MuJoCo steps of 2.5 ms).
Reward: metaworld's shaped v2 reward (0..10); ``info["is_success"]`` from metaworld's ``info["success"]``.
Episodes end on success (``terminate_on_success``) and are truncated after ``max_steps`` (500, MetaWorld's horizon).

Seeding: ``reset(seed=s)`` seeds metaworld's own env RNG (``SawyerXYZEnv.seed``) and draws a fresh variation
from it (``seeded_rand_vec``: metaworld's per-task random reset space: object position, and for pick-place the
goal too), so every seed gives its own scene, the same one whatever ran before. metaworld is imported on
construction, not with ``envs``.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .rendering import prepare_render
from .task_spec import TaskSpec

CONTROL_HZ = 80  # metaworld: frame_skip 5 x 2.5 ms
MAX_STEPS = 500  # metaworld's max_path_length
OBS_DIM = 39
ACT_DIM = 4


@contextlib.contextmanager
def quiet_metaworld() -> Iterator[None]:
    """Hold back the Python warnings metaworld's import and MT1 construction raise (gymnasium's logger warns
    through ``warnings`` too); errors still show. The filter is restored afterwards."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def task_names() -> list[str]:
    """Every MetaWorld v3 task name (imports metaworld)."""
    with quiet_metaworld():
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS
    return sorted(ALL_V3_ENVIRONMENTS)


class MetaWorldEnv(gym.Env):
    """One MetaWorld v3 task (metaworld 3.1.1) with its 39-dim state observation and 4-dim delta actions.

    ``task`` is a v3 task name such as ``button-press-v3`` (``envs.metaworld.task_names()`` lists all 50).
    ``sim_env`` is metaworld's ``SawyerXYZEnv`` and ``raw_obs`` its last float64 observation, which metaworld's
    scripted policies read (``envs.metaworld_expert``).

    Example::

        >>> import gymnasium as gym, envs
        >>> env = gym.make("falcon/MetaWorld-v0", task="drawer-open-v3")
        >>> obs, info = env.reset(seed=100000)
        >>> obs.shape, obs.dtype, env.action_space.shape
        ((39,), dtype('float32'), (4,))
        >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        >>> info["is_success"]
        False
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "button-press-v3",
        render_mode: str | None = None,
        *,
        terminate_on_success: bool = True,
        max_steps: int = MAX_STEPS,
        render_size: int = 256,
        render_camera: str = "corner",
    ) -> None:
        prepare_render(f"MetaWorld {task}", render_mode, render_size)
        if max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        self.render_mode = render_mode
        render = {}
        if render_mode is not None:
            render = dict(render_mode=render_mode, camera_name=render_camera, width=render_size, height=render_size)
        self.task = task
        self.terminate_on_success = terminate_on_success
        self.max_steps = max_steps
        with quiet_metaworld():
            import metaworld  # noqa: F401  (registers the Meta-World/* envs)
            from metaworld.env_dict import ALL_V3_ENVIRONMENTS

            if task not in ALL_V3_ENVIRONMENTS:
                raise ValueError(
                    f"unknown MetaWorld task {task!r}; valid names are metaworld v3 names such as 'button-press-v3', "
                    "listed by envs.metaworld.task_names()"
                )
            # seed=0: MT1's 50 stored variations come from a fixed RNG and the global numpy RNG is left alone
            self._mt1 = gym.make("Meta-World/MT1", env_name=task, seed=0, disable_env_checker=True, **render)
            self._mw = self._mt1.unwrapped
            self._mw.set_task(self._mt1.get_wrapper_attr("tasks")[0])  # MT1's settings: goal observable
            self._mw._freeze_rand_vec = False  # draw a fresh variation on each reset ...
            self._mw.seeded_rand_vec = True  # ... from the env's own (seeded) RNG, not numpy's global one
            self._mw.max_path_length = max(max_steps, MAX_STEPS)  # metaworld refuses to step past it
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACT_DIM,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float32)
        self._seeded = False
        self._steps = 0
        self._raw = np.zeros(OBS_DIM)

    @property
    def sim_env(self) -> Any:
        """metaworld's ``SawyerXYZEnv`` (``sim_env.data`` is the MuJoCo data): privileged state for experts."""
        return self._mw

    @property
    def raw_obs(self) -> np.ndarray:
        """metaworld's float64 observation from the last reset/step (what its scripted policies expect)."""
        return self._raw

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or not self._seeded:  # unseeded resets continue metaworld's stream
            self._mw.seed(int(seed) if seed is not None else int(self.np_random.integers(2**31)))
            self._seeded = True
        self._steps = 0
        raw, _ = self._mw.reset()
        self._raw = np.asarray(raw, dtype=np.float64)
        return self._raw.astype(np.float32), {"is_success": False}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACT_DIM,) or not np.isfinite(action).all():
            raise ValueError(f"{self.task}: action must be {ACT_DIM} finite numbers, got {action!r}")
        raw, reward, _, _, info = self._mw.step(np.clip(action, -1.0, 1.0).astype(np.float32))
        self._steps += 1
        self._raw = np.asarray(raw, dtype=np.float64)
        success = bool(info["success"])
        terminated = self.terminate_on_success and success
        truncated = not terminated and self._steps >= self.max_steps
        return self._raw.astype(np.float32), float(reward), terminated, truncated, {**info, "is_success": success}

    def render(self) -> np.ndarray | None:
        """The scene from ``render_camera`` (metaworld's ``corner`` by default) as [H, W, 3] uint8, with
        ``render_mode="rgb_array"``; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        return np.ascontiguousarray(self._mw.render()[::-1])  # metaworld's corner cameras render upside down

    def close(self) -> None:
        if getattr(self, "_mt1", None) is not None:
            self._mt1.close()
            self._mt1 = None


# the tasks this project collects demos for and bundles checkpoints of (easy to hard: buttons and drawers, doors,
# tool use, pick-and-place)
BENCHMARK_TASKS: tuple[str, ...] = ("button-press-v3", "drawer-open-v3", "door-open-v3", "hammer-v3", "pick-place-v3")
# the paper's Table 9: 3D Diffusion Policy DDIM-10 + Falcon NFE speedup (pick-place is not in it)
PAPER_DDIM10 = {"button-press-v3": 4.71, "drawer-open-v3": 2.55, "door-open-v3": 3.28, "hammer-v3": 3.25}


def task_spec(task: str) -> TaskSpec:
    """One MetaWorld v3 task as the benchmark task ``metaworld/TASK`` (its demos, checkpoints and results are kept
    per task). Does not import metaworld, so it does not check that ``task`` exists (``task_names()`` does).

    >>> task_spec("hammer-v3").name, task_spec("hammer-v3").paper_figure("ddim", 10)["speedup"]
    ('metaworld/hammer-v3', 3.25)
    """
    return TaskSpec(
        name=f"metaworld/{task}",
        env_id="falcon/MetaWorld-v0",
        entry_point="envs.metaworld:MetaWorldEnv",
        obs_dim=OBS_DIM,
        action_dim=ACT_DIM,
        max_steps=MAX_STEPS,
        success_rule="metaworld's info['success'] (the episode ends there, as the paper counts it); score: max reward",
        env_kwargs={"task": task},
        paper_env_kwargs={"terminate_on_success": False},  # the horizon, success or not (success: ever reached)
        expert="envs.metaworld_expert:expert_episode",
        expert_args=(task,),
        expert_name=f"metaworld.policies scripted policy for {task}",
        paper={"ddim": {"steps": 10, "speedup": PAPER_DDIM10[task]}} if task in PAPER_DDIM10 else {},
    )
