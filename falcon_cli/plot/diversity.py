"""``falcon plot diversity``: PushT trajectory diversity from a symmetric start, plain vs Falcon (the paper's
Fig. 3 setting)."""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np
import typer

from ..common import falcon_params, load_checked, solver_key, solver_steps
from ..options import SolverName, Steps, Workers
from ..registry import TEST_SEED_START
from ..runner import RunSpec, run_arm
from ..ui import console

# PushT's symmetric start: the T on the goal position, turned half a turn from the goal angle, and the agent on
# its symmetry axis; turning it either way round is equally good (the paper's Fig. 3 setting)
SYM_ANGLE = np.pi / 4 + np.pi
SYM_AXIS = np.array([-np.sin(SYM_ANGLE), np.cos(SYM_ANGLE)])  # block-frame +y (bar -> stem) in the world
SYM_BLOCK = np.array([256.0, 256.0])
SYM_AGENT = SYM_BLOCK - 150 * SYM_AXIS
SYM_STATE = [*SYM_AGENT, *SYM_BLOCK, SYM_ANGLE]


def path_side(path: np.ndarray, steps: int = 80) -> int:
    """+1 / -1: on which side of the T's symmetry axis the agent mostly travels during the first ``steps``."""
    rel = path[:steps] - SYM_BLOCK
    cross = rel[:, 0] * SYM_AXIS[1] - rel[:, 1] * SYM_AXIS[0]
    return 1 if cross.mean() >= 0 else -1


def mean_pairwise_distance(paths: list[np.ndarray], steps: int = 150) -> float:
    """Mean over rollout pairs of the mean per-step distance (px) between agent paths (padded with their end)."""
    fixed = [np.concatenate([p[:steps], np.repeat(p[-1:], max(0, steps - len(p)), 0)]) for p in paths]
    return float(np.mean([np.linalg.norm(a - b, axis=1).mean() for a, b in combinations(fixed, 2)]))


def _draw_scene(ax, size: int = 512) -> None:
    from envs.pusht import render_scene

    ax.imshow(render_scene(SYM_AGENT, np.array([*SYM_BLOCK, SYM_ANGLE]), size))
    ax.set_xticks([])
    ax.set_yticks([])


def diversity(
    env: str = typer.Argument("pusht", help="Env (pusht)."),
    ckpt: Path | None = typer.Option(None, help="Checkpoint (default: the bundled one)."),
    solver: SolverName = "ddpm",
    steps: Steps = None,
    rollouts: int = typer.Option(20, help="Rollouts per arm."),
    out: Path = typer.Option(Path("results/pusht_diversity.png"), help="PNG to write (a JSON of the measures too)."),
    workers: Workers = 2,
) -> None:
    """From one symmetric PushT start, roll out the expert, plain and Falcon; plot agent paths, print diversity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checkpoints import bundled

    if env != "pusht":
        raise typer.BadParameter("the diversity plot is defined for pusht")
    ckpt = ckpt or bundled(env)
    policy = load_checked(env, ckpt)
    key = solver_key(solver)
    n = solver_steps(key, policy, steps)
    extra = {"reset_to_state": SYM_STATE, "env_kwargs": {"legacy": False}}
    arms = [
        RunSpec(key, n, None, f"{key}-{n}", extra),
        RunSpec(key, n, falcon_params(policy, key, {}), f"{key}-{n} + Falcon", extra),
    ]
    seeds = list(range(TEST_SEED_START, TEST_SEED_START + rollouts))
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.8))
    report = {"env": env, "checkpoint": str(ckpt), "start_state": SYM_STATE, "arms": []}
    for ax, spec in zip(axes, [None, *arms], strict=True):
        if spec is None:  # the scripted expert that made the demos, from the same start
            from envs.pusht_expert import expert_episode

            spec = RunSpec("expert", None, None, "scripted expert")
            eps = [expert_episode(s, reset_to_state=SYM_STATE, legacy=False) for s in seeds]
            for e in eps:
                e["path"] = e["state"][:, :2]
                e["decisions"] = [{"nfe": 0}]
        else:
            eps = run_arm(env, str(ckpt), spec, seeds, workers, None, False, None)
        paths = [np.asarray(e["path"]) for e in eps]
        sides = [path_side(p) for p in paths]
        measures = {
            "label": spec.label,
            "rollouts": len(eps),
            "share_left": sides.count(1) / len(sides),
            "share_right": sides.count(-1) / len(sides),
            "mean_pairwise_path_distance_px": mean_pairwise_distance(paths),
            "success_rate": float(np.mean([bool(e["success"]) for e in eps])),
            "nfe_mean": float(np.mean([d["nfe"] for e in eps for d in e["decisions"]])),
        }
        report["arms"].append(measures)
        _draw_scene(ax)
        for p, side in zip(paths, sides, strict=True):
            ax.plot(p[:, 0], p[:, 1], color="tab:blue" if side > 0 else "tab:orange", alpha=0.6, lw=1)
        ax.set_title(
            f"{spec.label}: left {measures['share_left']:.0%} / right {measures['share_right']:.0%}\n"
            f"pairwise path dist {measures['mean_pairwise_path_distance_px']:.0f} px, "
            f"NFE {measures['nfe_mean']:.0f}",
            fontsize=9,
        )
        console.print(measures)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    out.with_suffix(".json").write_text(json.dumps(report, indent=1))
    console.print(f"wrote {out} and {out.with_suffix('.json')}")
