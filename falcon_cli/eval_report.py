"""The `falcon eval` report: one column per arm (plain and Falcon side by side), one row per measure, and the
plain-vs-Falcon mode comparison where the env has modes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.table import Table

from .modes import bootstrap_jsd, permutation_p
from .registry import get_task
from .runner import RunSpec
from .summary import progress_keys
from .ui import console


def show(
    env: str, ckpt: Path, rows: list[tuple[RunSpec, dict]], compared: dict | None = None, protocol: str = "success"
) -> None:
    """Print one column per arm (plain and Falcon side by side), one row per measure (modes where the env has them)."""
    task = get_task(env)
    horizon = f"{protocol} protocol" + (f", {task.max_steps} steps" if protocol == "paper" else "")
    progress = progress_keys(rows[0][1])
    table = Table(
        title=f"falcon eval {env} ({ckpt}), {rows[0][1]['episodes']} episodes, {horizon}",
        caption=task.success_rule if progress else None,  # what p1 (, p2, ...) mean for this task
    )
    table.add_column("measure")
    for spec, _ in rows:
        table.add_column(spec.label, justify="right")
    plain = {spec.solver: s for spec, s in rows if spec.falcon is None and spec.warm is None}

    def wall(spec: RunSpec, s: dict) -> str:
        base = plain.get(spec.solver)
        return f"{base['latency_ms_mean'] / s['latency_ms_mean']:.2f}x" if base else "-"

    measures = [
        ("mean score", lambda sp, s: f"{s['mean_score']:.3f} ± {s['score_ci95']:.3f}"),
        (
            f"{task.success_name} (95% CI)",
            lambda sp, s: f"{s['success_rate']:.0%} ({s['success_ci95'][0]:.0%}-{s['success_ci95'][1]:.0%})",
        ),
        ("NFE total / decision", lambda sp, s: f"{s['nfe_mean']:.1f} ± {s['nfe_std']:.1f}"),
        ("NFE denoise", lambda sp, s: f"{s['nfe_denoise_mean']:.1f} ± {s['nfe_denoise_std']:.1f}"),
        ("NFE scoring (batch)", lambda sp, s: f"{s['nfe_score_mean']:.2f} ({s['score_batch_mean']:.0f})"),
        ("NFE speedup", lambda sp, s: f"{s['speedup']:.2f}x"),
        ("NFE / env step", lambda sp, s: f"{s['nfe_per_step']:.2f}"),
        ("wall-clock speedup", wall),
        ("decision latency p50 / p95", lambda sp, s: f"{s['latency_ms_p50']:.0f} / {s['latency_ms_p95']:.0f} ms"),
        ("reuse / explore rate", lambda sp, s: f"{s['reuse_rate']:.0%} / {s['explore_rate']:.0%}"),
        ("episode wall time (sum)", lambda sp, s: f"{s['wall_s']:.0f} s"),
        ("Falcon buffer memory", lambda sp, s: f"{s['buffer_kb_max']:.1f} KB"),
        ("peak RSS", lambda sp, s: f"{s['peak_rss_mb']:.0f} MB"),
    ]
    for i, key in enumerate(k for k in progress if k != task.success_name):
        measures.insert(1 + i, (key, lambda sp, s, key=key: f"{s[key]:.0%}"))  # p1 (, p2, p3) before success
    if task.modes:
        for i, label in enumerate(task.modes):
            measures.append(
                (f"mode {label}", lambda sp, s, i=i: f"{s['modes']['freq'][i]:.0%} ({s['modes']['counts'][i]})")
            )
        measures.append(("no mode reached", lambda sp, s: f"{s['modes']['no_mode']}"))
        measures.append(
            (
                "mode entropy (bits)",
                lambda sp, s: f"{s['modes']['entropy_bits']:.2f} / {s['modes']['max_entropy_bits']:.0f}",
            )
        )
    for name, fmt in measures:
        table.add_row(name, *[fmt(spec, s) for spec, s in rows])
    console.print(table)
    if compared and np.isnan(compared["jsd_bits"]):
        console.print("modes, plain vs Falcon: no episode of one arm reached a mode, so the JSD is undefined")
    elif compared:
        lo, hi = compared["jsd_ci95"]
        console.print(
            f"modes, plain vs Falcon: Jensen-Shannon divergence {compared['jsd_bits']:.3f} bits "
            f"(bootstrap 95% CI {lo:.3f}-{hi:.3f}); permutation p = {compared['permutation_p']:.2f} "
            "(small p: Falcon changed the mode distribution)"
        )


def compare_modes(plain: list[dict], falcon: list[dict], labels: tuple[str, ...]) -> dict:
    """JSD between plain and Falcon mode distributions, its bootstrap 95% CI and a permutation p-value."""
    a, b = [e.get("mode") for e in plain], [e.get("mode") for e in falcon]
    jsd, ci = bootstrap_jsd(a, b, labels)
    return {"jsd_bits": jsd, "jsd_ci95": list(ci), "permutation_p": permutation_p(a, b, labels)}
