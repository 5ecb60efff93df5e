"""``falcon plot``: trajectory diversity from a symmetric start, and Falcon's start-point heatmap."""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np
import typer

from .common import falcon_params, load_checked, solver_key, solver_steps
from .options import SolverName, Steps, Workers
from .registry import TEST_SEED_START
from .runner import RunSpec, run_arm
from .ui import console

plot_app = typer.Typer(
    help="Plots: trajectory diversity (plain vs Falcon) and Falcon's start points.", no_args_is_help=True
)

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


@plot_app.command("diversity")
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


@plot_app.command("starts")
def starts(
    env: str = typer.Argument("pusht", help="Env (pusht)."),
    ckpt: Path | None = typer.Option(None, help="Checkpoint (default: the bundled one)."),
    solver: SolverName = "ddpm",
    steps: Steps = None,
    seed: int = typer.Option(TEST_SEED_START, help="Test seed of the episode."),
    out: Path = typer.Option(Path("results/pusht_starts.png")),
) -> None:
    """Falcon's start points over one episode: decision step x source decision step, colour = noise level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checkpoints import bundled

    ckpt = ckpt or bundled(env)
    policy = load_checked(env, ckpt)
    key = solver_key(solver)
    n = solver_steps(key, policy, steps)
    spec = RunSpec(key, n, falcon_params(policy, key, {}), f"{key}-{n} + Falcon")
    (ep,) = run_arm(env, str(ckpt), spec, [seed], 1, None, False, None)
    decisions = ep["decisions"]
    ta = policy.action_steps
    m = len(decisions)
    grid = np.full((m, m), np.nan)
    fresh = []
    for i, d in enumerate(decisions):
        if d["source_step"] is None:
            fresh.append(i)
            grid[i, i] = d["start_timestep"]
        else:
            grid[i, d["source_step"] // ta] = d["start_timestep"]
    fig, ax = plt.subplots(figsize=(6, 5))
    im = ax.imshow(grid.T, origin="lower", cmap="viridis", vmin=0, vmax=len(policy.alphas_cumprod) - 1)
    ax.scatter(fresh, fresh, marker="x", color="red", s=18, label="full chain from noise")
    ax.set_xlabel("decision step")
    ax.set_ylabel("source decision step of the start latent")
    ax.set_title(
        f"{spec.label}, seed {seed}: score {ep['score']:.2f}, NFE {np.mean([d['nfe'] for d in decisions]):.1f}",
        fontsize=9,
    )
    fig.colorbar(im, label="timestep started from (noise level)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    console.print(f"wrote {out}: {m} decisions, {m - len(fresh)} restarted from the buffer")


@plot_app.command("modes")
def modes(
    env: str = typer.Argument("blockpush", help="Env with discrete modes (blockpush)."),
    ckpt: Path | None = typer.Option(None, help="Checkpoint (default: the bundled one)."),
    from_json: Path | None = typer.Option(
        None, help="Plot an earlier `falcon eval ENV --compare --json F` run instead of running episodes."
    ),
    solver: SolverName = "ddpm",
    steps: Steps = None,
    episodes: int = typer.Option(50, help="Episodes per arm, on the test seeds."),
    expert: bool = typer.Option(True, "--expert/--no-expert", help="Add the scripted expert's modes on the seeds."),
    out: Path = typer.Option(Path("results/blockpush_modes.png"), help="PNG to write (a JSON of the counts too)."),
    workers: Workers = 2,
) -> None:
    """Paired bar chart of mode frequencies, plain vs Falcon (the paper's Fig. 11), with 95% CIs and the JSD."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checkpoints import bundled

    from .eval_report import compare_modes
    from .modes import mode_report
    from .registry import get_task
    from .summary import wilson

    task = get_task(env)
    if not task.modes:
        raise typer.BadParameter(f"{env} has no discrete modes; `falcon plot modes` is for blockpush")
    if from_json:
        report = json.loads(from_json.read_text())
        if len(report.get("runs", [])) != 2 or report["runs"][0]["falcon"] is not None:
            raise typer.BadParameter(f"{from_json} is not a `falcon eval {env} --compare --json` result")
        arms = [
            (f"{r['solver']}-{r['steps']}" + (" + Falcon" if r["falcon"] else ""), r["episodes"])
            for r in report["runs"]
        ]
        ckpt_name = report["checkpoint"]
    else:
        ckpt = ckpt or bundled(env)
        policy = load_checked(env, ckpt)
        key = solver_key(solver)
        n = solver_steps(key, policy, steps)
        seeds = list(range(TEST_SEED_START, TEST_SEED_START + episodes))
        specs = [
            RunSpec(key, n, None, f"{key}-{n}"),
            RunSpec(key, n, falcon_params(policy, key, {}), f"{key}-{n} + Falcon"),
        ]
        arms = [(s.label, run_arm(env, str(ckpt), s, seeds, workers, None, False, None)) for s in specs]
        ckpt_name = str(ckpt)
    if expert:
        seeds = [e["seed"] for e in arms[0][1]]
        experts = [task.expert_episode(s) for s in seeds]
        arms.insert(0, ("scripted expert", [{"mode": task.mode_of(e)} for e in experts]))
    compared = compare_modes(arms[-2][1], arms[-1][1], task.modes)
    fig, ax = plt.subplots(figsize=(7, 4))
    width = 0.8 / len(arms)
    result = {"env": env, "checkpoint": ckpt_name, "arms": [], "plain_vs_falcon": compared}
    for j, (label, eps) in enumerate(arms):
        rep = mode_report([e.get("mode") for e in eps], task.modes)
        moded = sum(rep["counts"])
        ci = [wilson(c, moded) for c in rep["counts"]]
        x = np.arange(len(task.modes)) + (j - (len(arms) - 1) / 2) * width
        freq = np.array(rep["freq"])
        err = np.stack([freq - [lo for lo, _ in ci], [hi for _, hi in ci] - freq]) if moded else None
        ax.bar(x, rep["freq"], width, yerr=err, capsize=3, label=f"{label} (H = {rep['entropy_bits']:.2f} bits)")
        result["arms"].append({"label": label, **rep})
    ax.axhline(0.25, color="grey", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(task.modes)), [f"block {m[0]} -> target {m[2]}" for m in task.modes])
    ax.set_ylabel("frequency of first entry (95% CI)")
    ax.set_title(
        f"{env}: modes, JSD plain vs Falcon {compared['jsd_bits']:.3f} bits "
        f"(95% CI {compared['jsd_ci95'][0]:.3f}-{compared['jsd_ci95'][1]:.3f}, p = {compared['permutation_p']:.2f})",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    out.with_suffix(".json").write_text(json.dumps(result, indent=1))
    for arm in result["arms"]:
        console.print(
            f"{arm['label']}: {dict(zip(arm['labels'], arm['counts'], strict=True))}, no mode {arm['no_mode']}"
        )
    console.print(f"wrote {out} and {out.with_suffix('.json')}")
