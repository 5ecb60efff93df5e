"""The benchmark's figures: success vs NFE per env, the ablation curves, and the compute frontier."""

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


LABEL_BELOW = 8  # the most points below the frontier a panel labels (a test-seed frontier has at most 9)


def plot_frontier(path: Path, summary: dict) -> None:
    """Success vs NFE per env step and vs the agent's wall-clock per env step: plain points with the plain frontier
    as a step line, Falcon and warm-start points on top, one colour per kind; the points above the frontier are
    labelled, and those below where there are at most ``LABEL_BELOW`` of them (the points on it, or a lever run's
    many below it, would hide each other: the table lists every point)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .frontier import MEASURES, plain_frontier

    rows = summary["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    style = {"plain": ("o", "0.55"), "Falcon": ("*", "C3"), "warm start": ("^", "C0")}
    for ax, (measure, key) in zip(axes, MEASURES.items(), strict=True):
        front = plain_frontier(rows, measure)
        xs = [r["summary"][key] for r in front]
        ys = [r["summary"]["success_rate"] for r in front]
        if xs:
            right = max(r["summary"][key] for r in rows) * 1.5
            ax.step([*xs, right], [*ys, ys[-1]], where="post", color="0.3", lw=1.2, label="plain frontier")
        below = sum(r["kind"] != "plain" and r.get("verdict", {}).get(measure) == "below" for r in rows)
        labelled = {"above", "below"} if below <= LABEL_BELOW else {"above"}
        for kind, (marker, colour) in style.items():
            pts = [r for r in rows if r["kind"] == kind]
            for i, r in enumerate(pts):
                s = r["summary"]
                lo, hi = s["success_ci95"]
                ax.errorbar(
                    s[key], s["success_rate"], yerr=[[s["success_rate"] - lo], [hi - s["success_rate"]]],
                    fmt=marker, color=colour, ms=10 if kind == "Falcon" else 6, capsize=2, alpha=0.85,
                    label=kind if i == 0 else None,
                )  # fmt: skip
                if kind != "plain" and r.get("verdict", {}).get(measure) in labelled:
                    ax.annotate(
                        f"{r['label'].split(',')[0]}, T_a {r['action_steps']}", (s[key], s["success_rate"]),
                        fontsize=6, alpha=0.8, xytext=(4, -8), textcoords="offset points",
                    )  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("network calls per env step (log)" if measure == "nfe" else "agent ms per env step (log)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (95% CI)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{summary['env']}: success vs compute per env step ({summary['protocol']} protocol)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
