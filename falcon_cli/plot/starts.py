"""``falcon plot starts``: where Falcon restarted at each decision of one episode (a heatmap of start points)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer

from ..common import falcon_params, load_checked, solver_key, solver_steps
from ..options import SolverName, Steps
from ..registry import TEST_SEED_START
from ..runner import RunSpec, run_arm
from ..ui import console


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
