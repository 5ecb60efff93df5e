"""What ``falcon tune`` shows and keeps: the survivors' table, every trial's point on a success-vs-compute plot,
and the JSON summary of the study."""

from __future__ import annotations

from pathlib import Path

from rich.table import Table

from ..bench.report import success_cell
from .search import MEASURES


def survivors_table(records: list[dict], reference: dict, best: dict | None, objective: str) -> Table:
    """The configurations that passed every rung, fastest first, beside the reference on the same seeds; one row
    per configuration (TPE proposes a good one again and again: its repeats, answered from the episode log, are
    counted in ``trials``)."""
    table = Table(title=f"falcon tune: configurations that keep the reference's success (objective: {objective})")
    for col in ("trial", "trials", "configuration", "success (95% CI)", "vs reference", "NFE / env step"):
        table.add_column(col, justify="left" if col in ("configuration", "success (95% CI)") else "right")
    table.add_column("ms / env step", justify="right")
    table.add_column("speedup", justify="right")
    ref = reference["summary"]
    key = MEASURES[objective]
    repeats: dict[str, list[dict]] = {}
    for r in sorted((r for r in records if r["verdict"] == "kept"), key=lambda r: (r["value"], r["number"])):
        repeats.setdefault(r["label"], []).append(r)
    table.add_row(
        "ref", "", reference["label"], success_cell(ref), "-", f"{ref['nfe_per_step']:.2f}",
        f"{ref['policy_ms_per_step']:.1f}", "1.00x",
    )  # fmt: skip
    for label, same in repeats.items():
        r = same[0]
        s, p = r["last_rung"]["summary"], r["last_rung"]["paired"]
        winner = best is not None and best["label"] == label
        table.add_row(
            str(r["number"]), str(len(same)), f"[bold]{label}[/]" if winner else label, success_cell(s),
            f"+{p['wins']} / -{p['losses']}", f"{s['nfe_per_step']:.2f}", f"{s['policy_ms_per_step']:.1f}",
            f"{ref[key] / s[key]:.2f}x",
        )  # fmt: skip
    return table


def final_table(final: list[dict], reference: dict, objective: str) -> Table:
    """The finalists (the near-ties, inert Falcon as plain), measured again interleaved on the final seeds, the
    winner first."""
    table = Table(title="final: the near-ties again, interleaved on the same seeds (winner first)")
    for col in ("from trial", "configuration", "success (95% CI)", "vs reference", "kept"):
        table.add_column(col, justify="left" if col in ("configuration", "success (95% CI)") else "right")
    table.add_column("search" if objective == "nfe" else "search ms", justify="right")
    table.add_column("NFE / env step" if objective == "nfe" else "ms / env step", justify="right")
    table.add_column("speedup", justify="right")
    ref = reference["summary"]
    key = MEASURES[objective]
    for i, f in enumerate(final):
        p = f["paired"]
        label = f["label"] + (" (folded: Falcon reused nothing)" if f["folded"] else "")
        table.add_row(
            str(f["from_trial"]), f"[bold]{label}[/]" if i == 0 and f["ok"] else label, success_cell(f["summary"]),
            f"+{p['wins']} / -{p['losses']}", "yes" if f["ok"] else "no", f"{f['search_value']:.2f}",
            f"{f['value']:.2f}", f"{ref[key] / f['value']:.2f}x",
        )  # fmt: skip
    return table


def plot_trials(path: Path, env: str, records: list[dict], reference: dict, best: dict | None, objective: str) -> None:
    """Success against compute per env step for every trial at the last rung it ran (hollow: dropped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = MEASURES[objective]
    unit = "agent ms per env step" if objective == "wall" else "network calls per env step"
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in records:
        if not r["last_rung"]:
            continue
        s = r["last_rung"]["summary"]
        colour = "C1" if r["point"]["falcon"] else "C2" if r["point"].get("warm") else "C0"
        kept = r["verdict"] == "kept"
        ax.plot(s[key], s["success_rate"], "o", color=colour, mfc=colour if kept else "none", ms=6, alpha=0.8)
    ref = reference["summary"]
    ax.plot(ref[key], ref["success_rate"], "k*", ms=12, label=f"reference: {reference['label']}")
    if best:
        s = best["last_rung"]["summary"]
        ax.plot(s[key], s["success_rate"], "r*", ms=14, label=f"winner: {best['label']}")
    ax.plot([], [], "o", color="C0", label="plain")
    ax.plot([], [], "o", color="C2", label="warm start")
    ax.plot([], [], "o", color="C1", label="Falcon (hollow: dropped)")
    ax.set_xscale("log")
    ax.set_xlabel(f"{unit} (log)")
    ax.set_ylabel("success rate (on the seeds it reached)")
    ax.set_title(f"{env}: every trial of falcon tune")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
