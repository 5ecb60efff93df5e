"""The benchmark's figures: success vs NFE per env, and the ablation curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .arms import ARMS
from .report import paper_figure


def plot_env(path: Path, env: str, per_solver: dict) -> None:
    """Success vs NFE per decision, one marker per arm, one colour per solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    markers = dict(zip(ARMS, ("o", "*", "P", "s", "^"), strict=True))
    for c, (solver, res) in enumerate(per_solver.items()):
        colour = f"C{c}"
        for arm in ARMS:
            s = res[arm]["summary"]
            lo, hi = s["success_ci95"]
            ax.errorbar(
                s["nfe_mean"],
                s["success_rate"],
                yerr=[[s["success_rate"] - lo], [hi - s["success_rate"]]],
                fmt=markers[arm],
                color=colour,
                ms=9 if arm == "Falcon shift" else 7,
                capsize=2,
                label=f"{solver} {arm}",
            )
        paper = paper_figure(env, solver, res["plain"]["spec"]["steps"])
        if paper:
            ax.axvline(res["plain"]["spec"]["steps"] / paper["speedup"], color=colour, ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("NFE per decision (log; dotted: the paper's Falcon NFE)")
    ax.set_ylabel("success rate (95% CI)")
    ax.set_title(f"{env}: success vs network calls")
    ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_ablation(png: Path, env: str, solver: str, steps: int, param: str, rows: list[dict], episodes: int) -> None:
    """Mean score (left axis) and NFE speedup (right) per value of ``param``; the plain score dotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    arms = rows[1:]
    x = np.arange(len(arms))
    ax.plot(x, [r["summary"]["mean_score"] for r in arms], "o-", color="tab:red", label="score")
    ax.axhline(rows[0]["summary"]["mean_score"], color="tab:red", ls=":", lw=1, label="plain score")
    ax.set_xticks(x, [r["label"].split("=")[-1] for r in arms])
    ax.set_xlabel(param)
    ax.set_ylabel("mean score", color="tab:red")
    ax2 = ax.twinx()
    ax2.plot(x, [r["summary"]["speedup"] for r in arms], "s-", color="tab:blue", label="NFE speedup")
    ax2.set_ylabel("NFE speedup", color="tab:blue")
    ax.set_title(f"{env}, {solver}-{steps}: ablation of {param} ({episodes} episodes each)", fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
