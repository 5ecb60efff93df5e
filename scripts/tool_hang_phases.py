"""Where a ToolHang policy's episodes go wrong in the tool phase: every 25 env steps, the tool's height, whether
the gripper touches it, and the ring (``tool_hole1_center``) against the frame's bar, read from the simulator.

Usage: python scripts/tool_hang_phases.py [--ckpt DIR] [--solver ddpm --steps 100] [--expert] SEED [SEED ...]

One JSON line per seed: ``success`` and ``rows`` of ``[env_step, state]``, the state being ``tool_z`` (m; 0.815 on
the table), ``held`` (a gripper geom touches the tool), ``grip_tool_mm`` (grip site to the tool's grip centre),
``ring_dist_mm`` (the ring centre's distance from the bar's line; success needs < 6.75), ``proj_mm`` (along the bar
from its free end, inward positive; success needs 4.6-91) and ``on_frame`` (robosuite's own check). The episode is
the one ``falcon eval --no-falcon`` runs for the seed (same solver, seed and T_a: the runs are seeded), so a failure
in an eval log can be looked at here. ``--expert`` runs the scripted expert from the same resets instead, to compare
the two (the expert's episodes end at success).
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

import envs  # noqa: F401  (registers the envs)
from checkpoints import load_policy
from falcon_cli.registry import get_task
from wrappers import FalconActionChunkWrapper


def tool_state(sim_env) -> dict:
    """The tool-phase state of robosuite's ToolHang env ``sim_env`` (see the module docstring)."""
    d = sim_env.sim.data
    ring = d.site_xpos[sim_env.obj_site_id["tool_hole1_center"]]
    free_end = d.site_xpos[sim_env.obj_site_id["frame_hang_site"]]
    corner = d.site_xpos[sim_env.obj_site_id["frame_intersection_site"]]
    u = (corner - free_end) / np.linalg.norm(corner - free_end)
    v = ring - free_end
    along = float(v @ u)
    tool = d.body_xpos[sim_env.obj_body_id["tool"]]
    grip = d.site_xpos[sim_env.robots[0].eef_site_id["right"]]
    return {
        "tool_z": round(float(tool[2]), 3),
        "ring_dist_mm": round(1000 * float(np.linalg.norm(v - along * u)), 1),
        "proj_mm": round(1000 * along, 1),
        "grip_tool_mm": round(1000 * float(np.linalg.norm(grip - tool)), 1),
        "held": bool(sim_env.check_contact(sim_env.robots[0].gripper["right"], sim_env.tool)),
        "on_frame": bool(sim_env._check_tool_on_frame()),
    }


def episode(policy, solver: str, steps: int, seed: int, every: int = 25) -> dict:
    """One seeded episode of ``policy`` (plain ``solver``-``steps``; None: the scripted expert), the tool state every
    ``every`` env steps."""
    task = get_task("tool_hang")
    env = task.make_env("success")
    try:
        obs, info = env.reset(seed=seed)
        if policy is None:
            from envs.tool_hang_expert import ToolHangExpert

            expert = ToolHangExpert(env.unwrapped)
            act = lambda _obs: expert.act()  # noqa: E731
        else:
            agent = FalconActionChunkWrapper(policy, solver, steps, falcon=None, seed=seed)
            agent.reset(seed=seed)
            act = agent.act
        rows = []
        for t in range(task.max_steps):
            obs, _, terminated, truncated, info = env.step(act(obs))
            if (t + 1) % every == 0 or terminated or truncated:
                rows.append((t + 1, tool_state(env.unwrapped.sim_env)))
            if terminated or truncated:
                break
        return {"seed": seed, "success": bool(info.get("is_success")), "rows": rows}
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seeds", type=int, nargs="+")
    parser.add_argument("--ckpt", default="checkpoints/tool_hang/in_training")
    parser.add_argument("--solver", default="ddpm")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--expert", action="store_true", help="run the scripted expert instead of --ckpt")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    policy = None if args.expert else load_policy(args.ckpt)
    for seed in args.seeds:
        print(json.dumps(episode(policy, args.solver, args.steps, seed)), flush=True)


if __name__ == "__main__":
    main()
