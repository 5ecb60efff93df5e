"""``falcon plot modes``: mode frequencies, plain vs Falcon (the paper's Fig. 11), with 95% CIs and the JSD."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from ..common import falcon_params, load_checked, solver_key, solver_steps
from ..options import SolverName, Steps, Workers
from ..registry import TEST_SEED_START
from ..runner import RunSpec, run_arm
from ..ui import console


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

    from ..eval_report import compare_modes
    from ..modes import mode_report
    from ..registry import get_task
    from ..summary import wilson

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
