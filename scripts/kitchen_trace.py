"""Where a Kitchen policy misses the microwave: the hand, in the handle's frame, when it closes the gripper for it.

For each episode (the policy plain; env and sampler seeded with the episode's seed, as `falcon eval` does) the first
open-to-close of the gripper after the light switch is done is the microwave grasp. The hand's offset from the handle
then, along the closed door's outward normal (+ = in front of the handle), its tangent and the vertical, and the base
joint (the arm swings it from about -0.7 at the light switch to about +1.4 at the microwave) sort a miss into: no
swing (closed with the base still on the light switch's side), off the handle (more than 3 cm from it), or on the
handle (within 3 cm: the grasp or the pull failed). The episodes run on past the last task to 280 steps.

Usage: .venv/bin/python scripts/kitchen_trace.py --ckpt checkpoints/kitchen/in_training --seed 200000 --episodes 40
       [--solver ddim --steps 16] [--workers 2] [--json results/kitchen_trace.jsonl] [--demos data/kitchen_dart.zarr]
With ``--demos`` (alone or not) it reports the same close in recorded demos and how near they bring the door to its
goal.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.kitchen import MAX_STEPS  # noqa: E402
from envs.kitchen_expert import DOOR_NORMAL as NORMAL  # noqa: E402  (the closed door's outward normal)

TANGENT = np.array([-NORMAL[1], NORMAL[0], 0.0])
ON_HANDLE_M = 0.03


def classify(grasp: dict | None) -> str:
    """A microwave miss's kind from its grasp record (``None``: the gripper never closed after the light switch).

    >>> classify({"base": -0.7, "offset": [0.0, 0.0, 0.0]}), classify({"base": 1.4, "offset": [0.06, 0.0, -0.08]})
    ('no swing', 'off the handle')
    >>> classify({"base": 1.4, "offset": [0.01, 0.0, -0.02]}), classify(None)
    ('on the handle', 'no close')
    """
    if grasp is None:
        return "no close"
    if grasp["base"] < 0.5:
        return "no swing"
    return "on the handle" if np.linalg.norm(grasp["offset"]) <= ON_HANDLE_M else "off the handle"


def trace(job: tuple[str, int, str, int]) -> dict:
    """One episode of the checkpoint (plain ``solver``-``steps``) from ``reset(seed)``: ``follow``'s record."""
    ckpt, seed, solver, steps = job
    import torch

    torch.set_num_threads(1)
    from checkpoints import load_policy
    from envs.kitchen import KitchenEnv
    from wrappers import FalconActionChunkWrapper

    env = KitchenEnv(terminate_on_success=False)
    try:
        obs, _ = env.reset(seed=seed)
        agent = FalconActionChunkWrapper(load_policy(ckpt), solver, steps, falcon=None, seed=seed)
        agent.reset(seed=seed)
        return {"seed": seed, **follow(env, obs, agent.act)}
    finally:
        env.close()


def follow(env: Any, obs: np.ndarray, act: Callable[[np.ndarray], np.ndarray], max_steps: int = MAX_STEPS) -> dict:
    """Step ``env`` (a reset ``KitchenEnv``) with ``act`` to ``max_steps``; its tasks and the microwave grasp (step,
    offset [normal, tangent, z] in m from the handle, the arm's joints; None if the gripper never closed after the
    light switch)."""
    import mujoco

    from envs.kitchen_expert import _site

    sim = env.sim
    site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
    prev, grasp, info = None, None, {"tasks_completed": []}
    for t in range(max_steps):
        action = act(obs)
        obs, _, _, _, info = env.step(action)
        if grasp is None and prev is not None and prev > 0 > action[7] and "light switch" in info["tasks_completed"]:
            v = sim.data.site_xpos[site] - _site(sim, "microhandle_site")
            offset = [round(float(v @ NORMAL), 3), round(float(v @ TANGENT), 3), round(float(v[2]), 3)]
            joints = [round(float(q), 3) for q in sim.data.qpos[:7]]
            grasp = {"step": t, "offset": offset, "base": joints[0], "joints": joints}
        prev = float(action[7])
    return {"tasks": list(info["tasks_completed"]), "grasp": grasp}


def _demos(path: Path, keys: tuple[str, ...]) -> Iterator[dict[str, np.ndarray]]:
    """Recorded demos (``falcon collect kitchen``'s zarr, read by ``read_episodes``) one by one, as arrays by key."""
    from falcon_cli.dataset import read_episodes

    arrays, ends, _ = read_episodes(path, keys)
    for start, end in zip(np.r_[0, ends[:-1]], ends, strict=True):
        yield {k: v[start:end] for k, v in arrays.items()}


def demo_closes(path: Path) -> np.ndarray:
    """The arm's joints [N, 7] at the same close in recorded demos: the first open-to-close of the recorded gripper
    action after the light switch is within the task's threshold of its goal (the observation's first 30 dims are
    MuJoCo's qpos, robot then objects, so the task's qpos indices apply)."""
    from gymnasium_robotics.envs.franka_kitchen.kitchen_env import BONUS_THRESH, OBS_ELEMENT_GOALS, OBS_ELEMENT_INDICES

    light, goal = OBS_ELEMENT_INDICES["light switch"], OBS_ELEMENT_GOALS["light switch"]
    joints = []
    for demo in _demos(path, ("obs", "action")):
        o, a = demo["obs"], demo["action"]
        lit = np.flatnonzero(np.linalg.norm(o[:, light] - goal, axis=1) < BONUS_THRESH)
        closes = [t for t in range(lit[0] + 1, len(a)) if a[t - 1, 7] > 0 > a[t, 7]] if len(lit) else []
        if closes:
            joints.append(o[closes[0], :7])
    return np.array(joints, dtype=float)


def door_shortfall(path: Path) -> np.ndarray:
    """Per recorded demo, how far the microwave door's angle stays from its goal at its closest (rad; the task counts
    within ``BONUS_THRESH``, 0.3): the margin the demos show the policy. From the recorded observations, each taken
    before its step's action (and with the env's observation noise), so a demo whose last task is done on its last
    step may read a little over 0.3."""
    from gymnasium_robotics.envs.franka_kitchen.kitchen_env import OBS_ELEMENT_GOALS, OBS_ELEMENT_INDICES

    door, goal = OBS_ELEMENT_INDICES["microwave"], OBS_ELEMENT_GOALS["microwave"]
    return np.array([np.linalg.norm(d["obs"][:, door] - goal, axis=1).min() for d in _demos(path, ("obs",))])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ckpt", default=None, help="The policy to trace (leave out with --demos: the demos only).")
    parser.add_argument("--seed", type=int, default=200000)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--solver", default="ddim")
    parser.add_argument("--steps", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="Write one line per episode here.")
    parser.add_argument("--demos", type=Path, default=None, help="Also the arm at the same close in these demos.")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.workers < 1:
        parser.error(f"--episodes and --workers must be >= 1, got {args.episodes} and {args.workers}")
    if args.ckpt is None and args.demos is None:
        parser.error("give --ckpt, --demos or both")
    for path in (args.ckpt and Path(args.ckpt), args.demos):
        if path and not path.exists():
            parser.error(f"not found: {path}")
    if args.ckpt:
        report_policy(args)
    if args.demos:
        joints, short = demo_closes(args.demos), door_shortfall(args.demos)
        lo, hi = np.percentile(joints, [5, 95], axis=0).round(2).tolist()
        print(f"demos ({len(short)}, {args.demos}): the door's closest approach to its goal, 5th / 50th / 95th / max")
        print(f"  {' / '.join(f'{x:.3f}' for x in np.percentile(short, [5, 50, 95, 100]))} rad (the task: within 0.3)")
        median = np.median(joints, 0).round(2).tolist()
        print(f"  the arm at the microwave close ({len(joints)}): joints 1-7 median {median}")
        print(f"    5th percentile {lo}, 95th {hi}")
    return 0


def report_policy(args: argparse.Namespace) -> None:
    """Run the traced episodes and print the misses by kind (``--json``: one line per episode)."""
    jobs = [(args.ckpt, s, args.solver, args.steps) for s in range(args.seed, args.seed + args.episodes)]
    with get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(trace, jobs)
    if args.json:
        args.json.write_text("".join(json.dumps(r) + "\n" for r in rows))
    reached = [r for r in rows if "light switch" in r["tasks"]]
    misses = [r for r in reached if "microwave" not in r["tasks"]]
    kinds = Counter(classify(r["grasp"]) for r in misses)
    print(f"{len(rows)} episodes, {len(reached)} with the light switch done, {len(misses)} of them miss the microwave")
    for kind in ("no swing", "off the handle", "on the handle", "no close"):
        print(f"  {kind}: {kinds.get(kind, 0)}")
    off = [r for r in misses if classify(r["grasp"]) == "off the handle"]
    done = [r for r in reached if "microwave" in r["tasks"] and r["grasp"]]
    for name, group in (("misses off the handle", off), ("microwave done", done)):
        if group:
            med = np.median([r["grasp"]["offset"] for r in group], axis=0).round(3).tolist()
            joints = np.median([r["grasp"]["joints"] for r in group], axis=0).round(2).tolist()
            print(f"  {name} ({len(group)}): median offset (normal, tangent, z) {med} m, arm joints 1-7 {joints} rad")


if __name__ == "__main__":
    raise SystemExit(main())
