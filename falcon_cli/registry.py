"""What the CLI knows per env: how to build it, its expert, its demo keys and observation adapter."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

TEST_SEED_START = 100_000


@dataclass(frozen=True)
class Task:
    name: str
    env_id: str
    env_kwargs: dict
    expert_name: str
    expert_episode: Callable[[int], dict]
    data_keys: tuple[str, ...]
    obs_type: str
    obs_dim: int
    action_dim: int
    obs_from_data: Callable[[dict], np.ndarray]  # demo arrays -> policy obs [N, D_o]
    obs_from_env: Callable[[np.ndarray], np.ndarray]  # env obs -> policy obs
    max_steps: int
    score: Callable[[list[float]], float] = max  # step rewards -> episode score (Diffusion Policy's runner rule)
    outcome: Callable[[list[float], dict], dict] | None = None  # extra per-episode fields (p1, mode, ...)
    modes: tuple[str, ...] = ()  # mode labels for the multimodality report
    success_name: str = "success"
    has_expert: bool = True
    abs_from_data: Callable[[dict], np.ndarray] | None = None  # demo arrays -> absolute actions (for --abs-action)


def unique_reward_sum(rewards: list[float]) -> float:
    """BlockPush's score: the sum of the distinct step rewards (0, 0.49, 0.51 or 1.0; ENV_FACTS 2)."""
    return float(sum(set(rewards)))


def blockpush_outcome(rewards: list[float], info: dict) -> dict:
    """p1 / p2 and the mode: which block entered which target first (``"1-2"``: block 1 into target 2)."""
    total = unique_reward_sum(rewards)
    entries = [tuple(int(v) for v in e) for e in info.get("entries", [])]
    mode = f"{entries[0][0] + 1}-{entries[0][1] + 1}" if entries else None
    return {"p1": total > 0.4, "p2": total > 0.9, "mode": mode, "entries": entries}


def _pusht() -> Task:
    from envs.pusht_expert import expert_episode

    return Task(
        name="pusht",
        env_id="falcon/PushT-v0",
        env_kwargs={"obs_type": "keypoints"},
        expert_name="PushTExpert (simulated-push planner)",
        expert_episode=expert_episode,
        data_keys=("state", "keypoint", "action"),
        obs_type="keypoints",
        obs_dim=20,
        action_dim=2,
        obs_from_data=lambda d: np.concatenate([d["keypoint"].reshape(len(d["keypoint"]), -1), d["state"][:, :2]], 1),
        obs_from_env=lambda obs: obs[..., :20],
        max_steps=300,
    )


def _blockpush() -> Task:
    from envs.blockpush_oracle import oracle_episode

    return Task(
        name="blockpush",
        env_id="falcon/BlockPush-v0",
        env_kwargs={},
        expert_name="BlockPushOracle (multimodal oriented push)",
        expert_episode=oracle_episode,
        data_keys=("obs", "action"),
        obs_type="state",
        obs_dim=16,
        action_dim=2,
        obs_from_data=lambda d: d["obs"],
        obs_from_env=lambda obs: obs,
        max_steps=350,
        score=unique_reward_sum,
        outcome=blockpush_outcome,
        modes=("1-1", "1-2", "2-1", "2-2"),
        success_name="p2",
        abs_from_data=lambda d: d["obs"][:, 8:10] + d["action"],  # effector target + delta (ENV_FACTS 2.2)
    )


# obs dims, action dims and runner lengths (ENV_FACTS section 3); transport and tool_hang have no expert (yet)
ROBOMIMIC = {"lift": (19, 7, 400), "can": (23, 7, 400), "square": (23, 7, 400), "transport": (59, 14, 700)}
ROBOMIMIC["tool_hang"] = (53, 7, 700)
ROBOMIMIC_EXPERTS = ("lift", "can", "square")
ENV_IDS = {"tool_hang": "falcon/ToolHang-v0"}


def _robomimic(name: str) -> Callable[[], Task]:
    def make() -> Task:
        from envs.robomimic_expert import expert_episode

        obs_dim, action_dim, max_steps = ROBOMIMIC[name]
        return Task(
            name=name,
            env_id=ENV_IDS.get(name, f"falcon/{name.capitalize()}-v0"),
            # the score is the max reward, which cannot change after success: ending there saves time
            env_kwargs={"terminate_on_success": True},
            expert_name=f"{name.capitalize()}Expert (phase-based, privileged state)",
            expert_episode=partial(expert_episode, name),
            data_keys=("obs", "action"),
            obs_type="state",
            obs_dim=obs_dim,
            action_dim=action_dim,
            obs_from_data=lambda d: d["obs"],
            obs_from_env=lambda obs: obs,
            max_steps=max_steps,
            has_expert=name in ROBOMIMIC_EXPERTS,
        )

    return make


METAWORLD_TASKS = ("button-press-v3", "drawer-open-v3", "door-open-v3", "hammer-v3", "pick-place-v3")
# the paper's Table 9: 3D Diffusion Policy DDIM-10 + Falcon NFE speedup (pick-place is not in it)
PAPER_METAWORLD_DDIM10 = {"button-press-v3": 4.71, "drawer-open-v3": 2.55, "door-open-v3": 3.28, "hammer-v3": 3.25}


def metaworld_task(task: str) -> Task:
    """One MetaWorld v3 task as env ``metaworld/TASK`` (its demos, checkpoints and results are kept per task)."""
    from envs.metaworld_expert import expert_episode

    return Task(
        name=f"metaworld/{task}",
        env_id="falcon/MetaWorld-v0",
        env_kwargs={"task": task},  # ends on success, as the paper's evaluation counts it
        expert_name=f"metaworld.policies scripted policy for {task}",
        expert_episode=partial(expert_episode, task),
        data_keys=("obs", "action"),
        obs_type="state",
        obs_dim=39,
        action_dim=4,
        obs_from_data=lambda d: d["obs"],
        obs_from_env=lambda obs: obs,
        max_steps=500,
        score=lambda rewards: float(max(rewards)),
    )


def env_name(env: str, task: str | None) -> str:
    """The env key the CLI works with: ``metaworld`` + ``--task T`` becomes ``metaworld/T``."""
    import typer

    if env == "metaworld":
        if not task:
            raise typer.BadParameter(f"metaworld needs --task, e.g. --task {METAWORLD_TASKS[0]}")
        return f"metaworld/{task}"
    if task:
        raise typer.BadParameter(f"--task is for metaworld only, not {env}")
    return env


def cli_name(env: str) -> str:
    """How a user names ``env`` on the command line (``metaworld/T`` is ``metaworld --task T``)."""
    return env.replace("metaworld/", "metaworld --task ", 1)


TASKS: dict[str, Callable[[], Task]] = {  # envs with `falcon eval`
    "pusht": _pusht,
    "blockpush": _blockpush,
    **{name: _robomimic(name) for name in ROBOMIMIC},
}
DEMO_TASKS: dict[str, Callable[[], Task]] = {**TASKS}  # envs with an expert


def get_task(name: str, need_expert: bool = False) -> Task:
    """The env's Task; with ``need_expert``, refuse envs that have no scripted expert."""
    import typer

    if name.startswith("metaworld/"):
        from envs.metaworld import task_names

        mw = name.split("/", 1)[1]
        if mw not in task_names():
            raise typer.BadParameter(f"unknown MetaWorld task {mw!r}; e.g. {', '.join(METAWORLD_TASKS)}")
        return metaworld_task(mw)
    if name not in DEMO_TASKS:
        raise typer.BadParameter(f"unknown env {name!r}; available: {', '.join(DEMO_TASKS)}, metaworld --task T")
    task = DEMO_TASKS[name]()
    if need_expert and not task.has_expert:
        experts = [n for n in DEMO_TASKS if DEMO_TASKS[n]().has_expert]
        raise typer.BadParameter(f"{name} has no scripted expert; envs with one: {', '.join(experts)}")
    return task
