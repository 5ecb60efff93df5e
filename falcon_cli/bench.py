"""``falcon bench``: plain vs Falcon vs equal-NFE and warm-start baselines on the bundled checkpoints.

For each env and base solver, five arms on the same seeds: the plain solver; Falcon with the checkpoint's
recommended parameters in the paper's scheme (``shift=False``) and time-aligned (``shift=True``); the same solver
with as many steps as the recommended Falcon arm's mean NFE ("equal-NFE"); and a warm start at that NFE (the
previous chunk shifted by T_a and noised to the timestep that leaves that many steps). Results go to JSON, PNG
plots and a generated ``BENCHMARKS.md``; every episode is logged as it ends, so an interrupted run resumes.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import shlex
from pathlib import Path

import numpy as np
import typer
from rich.table import Table
from typer.core import TyperGroup

from .eval_cmd import DEFAULT_STEPS, SOLVER_NAMES, falcon_params, load_checked
from .evaluate import RunSpec, run_arm, summarize
from .registry import PAPER_METAWORLD_DDIM10, TASKS, TEST_SEED_START, get_task
from .ui import console, progress_bar

# The paper's figures beside ours (NFE speedup of X+Falcon over X; RoboMimic: the ph datasets, Table 3;
# BlockPush: Tables 11-12, DDPM only). The paper has no PushT table.
PAPER = {
    "blockpush": {"ddpm": {"speedup": 2.8, "success": 0.97, "plain_success": 0.94}},
    "lift": {"ddpm": {"speedup": 7.78}, "ddim": {"speedup": 2.13}, "dpmsolver++": {"speedup": 2.48}},
    "can": {"ddpm": {"speedup": 2.84}, "ddim": {"speedup": 2.45}, "dpmsolver++": {"speedup": 1.09}},
    "square": {"ddpm": {"speedup": 2.70}, "ddim": {"speedup": 2.15}, "dpmsolver++": {"speedup": 1.11}},
    # MetaWorld, Table 9: DDIM with 10 steps only
    **{f"metaworld/{t}": {"ddim": {"speedup": v, "steps": 10}} for t, v in PAPER_METAWORLD_DDIM10.items()},
}


def paper_figure(env: str, solver: str, steps: int) -> dict:
    """The paper's figure for this env and solver, when it used the same number of steps ({} if none)."""
    paper = PAPER.get(env, {}).get(solver, {})
    return paper if paper.get("steps", DEFAULT_STEPS[solver]) == steps else {}


def parse_steps(text: str) -> dict[str, int]:
    """``"ddim=10,dpmsolver=20"`` -> steps per solver, over the defaults (DDPM 100, DDIM 16, DPM-Solver++ 16)."""
    steps = dict(DEFAULT_STEPS)
    for item in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = item.partition("=")
        key = SOLVER_NAMES.get(name.strip().lower())
        if key is None or not value.strip().isdigit() or int(value) < 1:
            raise typer.BadParameter(f"--steps takes SOLVER=N pairs, e.g. ddim=10; got {item!r}")
        steps[key] = int(value)
    return steps


ARMS = ("plain", "Falcon", "Falcon shift", "equal-NFE", "warm start")
ABLATE_PARAMS = ("epsilon", "delta", "k_min", "kappa", "buffer_size", "score_stride", "selection")


class _DefaultRun(TyperGroup):
    """``falcon bench [ENV ...]`` runs the benchmark; ``falcon bench ablate ...`` the ablations."""

    def parse_args(self, ctx, args):
        if not args or (args[0] not in self.commands and args[0] not in ("--help", "-h")):
            args = ["run", *args]
        return super().parse_args(ctx, args)


bench_app = typer.Typer(
    cls=_DefaultRun,
    help="Benchmark: `falcon bench [ENV ...]` (five arms per solver, BENCHMARKS.md) and `falcon bench ablate ENV`.",
)


def bundled_envs() -> list[str]:
    """Envs with `falcon eval` whose bundled checkpoint exists."""
    from checkpoints import bundled

    from .registry import METAWORLD_TASKS, metaworld_task

    names = [*TASKS, *(metaworld_task(t).name for t in METAWORLD_TASKS)]
    return [env for env in names if (bundled(env) / "config.json").exists()]


def _common_options(out: Path, workers: int, threads: int | None, smoke: bool) -> list[str]:
    """The output and parallelism options, as a recorded command line shows them."""
    return (
        [f"--out {shlex.quote(str(out))}", f"--workers {workers}"]
        + ([f"--threads {threads}"] if threads else [])
        + (["--smoke"] if smoke else [])
    )


def slug(env: str) -> str:
    """File-name form of an env name (``metaworld/hammer-v3`` -> ``metaworld-hammer-v3``)."""
    return env.replace("/", "-")


def falcon_arms(policy, solver: str, n: int) -> tuple[RunSpec, RunSpec, bool]:
    """Falcon in the paper's scheme and time-aligned, with the checkpoint's other recommended parameters.

    Returns both arms and whether the checkpoint recommends ``shift=True`` (that arm then sets equal NFE).
    """
    rec = falcon_params(policy, solver, {})
    literal = RunSpec(solver, n, {**rec, "shift": False}, "Falcon")
    shifted = RunSpec(solver, n, {**rec, "shift": True}, "Falcon shift")
    return literal, shifted, bool(rec["shift"])


def _extra(smoke_steps: int | None) -> dict:
    return {"max_steps": smoke_steps} if smoke_steps else {}


def run_solver(
    env: str,
    ckpt: Path,
    policy,
    solver: str,
    n: int,
    seeds: list[int],
    workers: int,
    log: Path,
    smoke_steps,
    progress,
    threads: int | None = None,
) -> dict:
    """The five arms for one env and solver; returns {arm: summary} plus the equal-NFE step count."""
    extra = _extra(smoke_steps)
    plain = RunSpec(solver, n, None, "plain", extra)
    literal, shifted, rec_shift = falcon_arms(policy, solver, n)
    literal.extra = shifted.extra = extra
    out: dict = {}
    modes = get_task(env).modes
    for spec in (plain, literal, shifted):
        spec.label = f"{env} {solver}-{n} {spec.label}"
        eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
        out[spec.label.split(f"{n} ", 1)[1]] = {"spec": spec.__dict__, "summary": summarize(eps, n, modes)}
    ref = out["Falcon shift" if rec_shift else "Falcon"]["summary"]
    k = max(1, min(n, math.ceil(ref["nfe_mean"])))
    equal = RunSpec(solver, k, None, f"{env} {solver}-{n} equal-NFE ({k} steps)", extra)
    warm = RunSpec(
        solver, n, None, f"{env} {solver}-{n} warm start ({k} steps)", extra, {"steps": k, "source": "chunk"}
    )
    for name, spec in (("equal-NFE", equal), ("warm start", warm)):
        eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
        out[name] = {"spec": spec.__dict__, "summary": summarize(eps, n, modes)}
    out["equal_nfe_steps"] = k
    out["recommended"] = "Falcon shift" if rec_shift else "Falcon"
    return out


def _row(name: str, s: dict, base: dict) -> list[str]:
    lo, hi = s["success_ci95"]
    return [
        name,
        f"{s['success_rate']:.0%} ({lo:.0%}-{hi:.0%})",
        f"{s['mean_score']:.3f} ± {s['score_ci95']:.3f}",
        f"{s['nfe_denoise_mean']:.1f} / {s['nfe_score_mean']:.2f} / {s['nfe_mean']:.1f}",
        f"{s['speedup']:.2f}x",
        f"{s['latency_ms_p50']:.1f} / {s['latency_ms_p95']:.1f}",
        f"{s['score_net_ms_mean']:.1f} / {s['falcon_ms_mean']:.2f}",
        f"{base['latency_ms_mean'] / s['latency_ms_mean']:.2f}x",
        f"{s['buffer_kb_max']:.0f}",
        f"{s['peak_rss_mb']:.0f}",
    ]


HEADER = [
    "arm",
    "success (95% CI)",
    "score ± 95% CI",
    "NFE denoise / score / total",
    "NFE speedup",
    "latency p50 / p95 ms",
    "scoring call / Falcon own ms",
    "wall speedup",
    "buffer KB",
    "peak RSS MB",
]


def checks(env: str, solver: str, res: dict) -> list[str]:
    """The issue's targets, measured: Falcon vs plain, vs equal-NFE, vs the paper, wall vs NFE speedup."""
    plain = res["plain"]["summary"]
    rec_name = res["recommended"]
    rec = res[rec_name]["summary"]
    equal = res["equal-NFE"]["summary"]
    diff = round((rec["success_rate"] - plain["success_rate"]) * 100, 6)  # -2.0000000000000018 is 2 points
    vs_equal = round((rec["success_rate"] - equal["success_rate"]) * 100, 6)
    wall = plain["latency_ms_mean"] / rec["latency_ms_mean"]
    lines = [
        f"{rec_name} vs plain: {diff:+.0f} points ({'within' if diff >= -2 else 'NOT within'} 2 points)",
        f"{rec_name} vs equal-NFE ({res['equal_nfe_steps']} steps): {vs_equal:+.0f} points",
        f"wall-clock speedup {wall:.2f}x vs NFE speedup {rec['speedup']:.2f}x "
        f"({'>=' if wall >= 0.85 * rec['speedup'] else '<'} 0.85x of it)",
    ]
    paper = paper_figure(env, solver, res["plain"]["spec"]["steps"])
    if paper:
        ok = rec["speedup"] >= paper["speedup"]
        lines.append(
            f"paper's NFE speedup {paper['speedup']:.2f}x: ours {rec['speedup']:.2f}x ({'met' if ok else 'not met'})"
        )
    return lines


def write_markdown(path: Path, report: dict, assets: str = "") -> None:
    """BENCHMARKS.md: the command and machine on top, then per env and solver the five arms and the checks."""
    lines = [
        "# Falcon benchmarks",
        "",
        "Generated by `falcon bench`; do not edit by hand. Rerun with the command below.",
        "",
        f"- command: `{report['command']}`",
        f"- date: {report['date']}",
        f"- machine: {report['machine']}",
        f"- torch {report['torch']}, {report['threads']} thread(s) per worker, {report['workers']} worker(s)",
        f"- seeds: {report['seeds'][0]}-{report['seeds'][-1]} ({len(report['seeds'])} episodes per arm)",
        "",
        "Arms: plain solver; Falcon with the checkpoint's recommended parameters in the paper's scheme",
        "(`shift=False`) and time-aligned (`shift=True`); the same solver with ceil(recommended Falcon arm's mean NFE)",
        "steps (equal-NFE); a warm start at that NFE (previous chunk shifted by T_a, noised to the timestep leaving",
        "that many steps). NFE speedup = plain steps / mean NFE per decision (scoring call included); wall speedup =",
        "plain mean decision latency / the arm's. Peak RSS: the largest high-water mark of a worker process",
        "(torch, the simulator and every episode that worker ran).",
        "",
    ]
    for env, per_solver in report["results"].items():
        lines += [f"## {env}", "", f"![success vs NFE]({assets}{Path(report['plots'][env]).name})", ""]
        for solver, res in per_solver.items():
            n = res["plain"]["spec"]["steps"]
            lines += [f"### {env}, {solver}-{n} (recommended Falcon arm: {res['recommended']})", ""]
            lines += ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
            base = res["plain"]["summary"]
            for arm in ARMS:
                name = arm if arm not in ("equal-NFE", "warm start") else f"{arm} ({res['equal_nfe_steps']} steps)"
                lines.append("| " + " | ".join(_row(name, res[arm]["summary"], base)) + " |")
            if "modes" in base:
                lines += ["", "| arm | " + " | ".join(f"mode {m}" for m in base["modes"]["labels"]) + " | entropy |"]
                lines.append("|" + "---|" * (len(base["modes"]["labels"]) + 2))
                for arm in ARMS:
                    m = res[arm]["summary"]["modes"]
                    cells = [f"{f:.0%}" for f in m["freq"]]
                    lines.append(f"| {arm} | " + " | ".join(cells) + f" | {m['entropy_bits']:.2f} bits |")
            paper = paper_figure(env, solver, n)
            lines += ["", "Checks:", ""] + [f"- {c}" for c in checks(env, solver, res)]
            if "success" in paper:
                lines.append(f"- paper: success {paper['plain_success']:.0%} plain, {paper['success']:.0%} with Falcon")
            lines.append("")
    lines += ablation_markdown(report.get("ablations", []), assets)
    path.write_text("\n".join(lines))


def ablation_markdown(ablations: list[dict], assets: str = "") -> list[str]:
    """One table per `falcon bench ablate` result found in the output folder (the paper's ablation figures)."""
    if not ablations:
        return []
    lines = ["## Ablations", "", "From `falcon bench ablate` runs in the same output folder (command above each).", ""]
    for a in ablations:
        lines += [f"### {a['env']}, {a['solver']}-{a['steps']}: {a['param']}", ""]
        if a.get("command"):
            lines += [f"`{a['command']}`", ""]
        lines += [f"![ablation of {a['param']}]({assets}{Path(a['png']).name})", ""] if a.get("png") else []
        head = "| value | success (95% CI) | score | NFE total | NFE speedup | wall speedup | scoring call ms |"
        lines += [head, "|---" * 7 + "|"]
        base = a["rows"][0]["summary"]
        for r in a["rows"]:
            s = r["summary"]
            lo, hi = s["success_ci95"]
            lines.append(
                f"| {r['label']} | {s['success_rate']:.0%} ({lo:.0%}-{hi:.0%}) | {s['mean_score']:.3f} | "
                f"{s['nfe_mean']:.1f} | {s['speedup']:.2f}x | {base['latency_ms_mean'] / s['latency_ms_mean']:.2f}x | "
                f"{s.get('score_net_ms_mean', 0.0):.1f} |"
            )
        lines.append("")
    return lines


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


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"
    )


@bench_app.command("run")
def run(
    envs: list[str] | None = typer.Argument(None, help="Envs (default: every env with a bundled checkpoint)."),
    episodes: int = typer.Option(50, help="Episodes per arm, on test seeds from --seed."),
    seed: int = typer.Option(TEST_SEED_START),
    solvers: str = typer.Option("ddpm,ddim,dpmsolver", help="Comma-separated base solvers."),
    steps: str = typer.Option("", help="Solver steps, e.g. ddim=10 (default: ddpm=100, ddim=16, dpmsolver=16)."),
    out: Path = typer.Option(Path("results/bench"), help="Folder for JSON, episode logs and plots."),
    md: Path | None = typer.Option(None, help="Markdown report (default: BENCHMARKS.md, or OUT/ with --smoke)."),
    workers: int = typer.Option(2, help="Episodes in parallel (processes)."),
    threads: int | None = typer.Option(None, help="torch threads per worker (default: cores / workers)."),
    smoke: bool = typer.Option(False, help="2 episodes of 24 steps per arm: checks the pipeline, not the numbers."),
    fresh: bool = typer.Option(False, help="Delete earlier episode logs instead of resuming from them."),
) -> None:
    """Five arms per env and solver (plain, Falcon, Falcon shift, equal-NFE, warm start); resumable."""
    import torch

    from checkpoints import bundled

    envs = envs or bundled_envs()
    for env in envs:
        get_task(env)
    steps_for = parse_steps(steps)
    episodes, smoke_steps = (2, 24) if smoke else (episodes, None)
    md = md or (out / "BENCHMARKS.md" if smoke else Path("BENCHMARKS.md"))
    seeds = list(range(seed, seed + episodes))
    out.mkdir(parents=True, exist_ok=True)
    report = {
        "command": " ".join(
            ["falcon bench", *envs, f"--episodes {episodes}", f"--seed {seed}", f"--solvers {solvers}"]
            + ([f"--steps {steps}"] if steps else [])
            + _common_options(out, workers, threads, smoke)
        ),
        "date": datetime.date.today().isoformat(),
        "machine": _machine(),
        "torch": torch.__version__,
        "threads": threads or max(1, (os.cpu_count() or 1) // max(1, workers)),
        "workers": workers,
        "seeds": seeds,
        "smoke": smoke,
        "results": {},
        "plots": {},
    }
    with progress_bar() as progress:
        for env in envs:
            ckpt = bundled(env)
            policy = load_checked(env, ckpt)
            log = out / f"bench_{slug(env)}.episodes.jsonl"
            if fresh and log.exists():
                log.unlink()
            report["results"][env] = {}
            for name in solvers.split(","):
                key = SOLVER_NAMES.get(name.strip().lower())
                if key is None:
                    raise typer.BadParameter(f"unknown solver {name!r}; use ddpm, ddim, dpmsolver")
                n = steps_for[key]
                res = run_solver(env, ckpt, policy, key, n, seeds, workers, log, smoke_steps, progress, threads)
                report["results"][env][key] = res
            plot = out / f"bench_{slug(env)}.png"
            plot_env(plot, env, report["results"][env])
            report["plots"][env] = str(plot)
    report["ablations"] = [json.loads(p.read_text()) for p in sorted(out.glob("ablate_*.json"))]
    (out / "bench.json").write_text(json.dumps(report, indent=1))
    if md.parent.resolve() == out.resolve():
        write_markdown(md, report)
    else:  # the report's plots go to a folder beside it: benchmarks/ for BENCHMARKS.md
        assets = md.parent / md.stem.lower()
        assets.mkdir(parents=True, exist_ok=True)
        for plot in [*report["plots"].values(), *(a["png"] for a in report["ablations"] if a.get("png"))]:
            (assets / Path(plot).name).write_bytes(Path(plot).read_bytes())
        write_markdown(md, report, f"{assets.name}/")
    for env, per_solver in report["results"].items():
        table = Table(title=f"falcon bench {env}, {episodes} episodes per arm")
        for h in HEADER:
            table.add_column(h, justify="right")
        for solver, res in per_solver.items():
            for arm in ARMS:
                table.add_row(*_row(f"{solver} {arm}", res[arm]["summary"], res["plain"]["summary"]))
        console.print(table)
        for solver, res in per_solver.items():
            for line in checks(env, solver, res):
                console.print(f"  {env} {solver}: {line}")
    console.print(f"wrote {out / 'bench.json'} and {md}")


@bench_app.command("ablate")
def ablate(
    env: str = typer.Argument(..., help="Env with a bundled checkpoint."),
    param: str = typer.Option(..., help="epsilon | delta | k_min | kappa | buffer_size | score_stride | selection"),
    values: str = typer.Option(
        "", help="Comma-separated values (selection: adaptive,K/2,K/5; default: a sweep around the checkpoint's)."
    ),
    solver: str = typer.Option("ddpm"),
    steps: int | None = typer.Option(None),
    episodes: int = typer.Option(30, help="Episodes per value, on test seeds from --seed."),
    seed: int = typer.Option(TEST_SEED_START),
    out: Path = typer.Option(Path("results/bench"), help="Folder for the JSON, log and PNG."),
    workers: int = typer.Option(2, help="Episodes in parallel (processes)."),
    threads: int | None = typer.Option(None, help="torch threads per worker (default: cores / workers)."),
    smoke: bool = typer.Option(False, help="2 episodes of 24 steps per value."),
) -> None:
    """Score and NFE speedup against one Falcon parameter (the paper's ablations), or adaptive vs fixed starts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from checkpoints import bundled

    if param not in ABLATE_PARAMS:
        raise typer.BadParameter(f"--param must be one of {', '.join(ABLATE_PARAMS)}")
    key = SOLVER_NAMES[solver]
    n = steps or DEFAULT_STEPS[key]
    ckpt = bundled(env)
    policy = load_checked(env, ckpt)
    rec = falcon_params(policy, key, {})
    defaults = {
        "epsilon": "0.01,0.03,0.05,0.1,0.2",
        "delta": "0,0.05,0.1,0.2,0.5",
        "k_min": "0,10,30,50,70",
        "kappa": "0,0.5,1,5,20",
        "buffer_size": "5,10,20,50,100",
        "score_stride": "1,2,4,8",
        "selection": "adaptive,K/2,K/5",
    }
    vals = [v.strip() for v in (values or defaults[param]).split(",") if v.strip()]
    episodes, extra = (2, {"max_steps": 24}) if smoke else (episodes, {})
    seeds = list(range(seed, seed + episodes))
    out.mkdir(parents=True, exist_ok=True)
    log = out / f"ablate_{slug(env)}_{param}.episodes.jsonl"
    specs = [RunSpec(key, n, None, "plain", extra)]
    for v in vals:
        if param == "selection":
            if v == "adaptive":
                specs.append(RunSpec(key, n, rec, v, extra))
            else:
                frac = int(v.split("/")[1])
                specs.append(RunSpec(key, n, None, v, extra, {"steps": max(1, n // frac), "source": "chain"}))
        else:
            cast = int if param in ("k_min", "buffer_size", "score_stride") else float
            specs.append(RunSpec(key, n, {**rec, param: cast(v)}, f"{param}={v}", extra))
    rows = []
    modes = get_task(env).modes
    with progress_bar() as progress:
        for spec in specs:
            eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
            rows.append({"label": spec.label, "spec": spec.__dict__, "summary": summarize(eps, n, modes)})
    png = out / f"ablate_{slug(env)}_{param}.png"
    command = " ".join(
        ["falcon bench ablate", env, f"--param {param}", f"--values {','.join(vals)}", f"--solver {solver}"]
        + [f"--episodes {len(seeds)}", f"--seed {seed}"]
        + ([f"--steps {steps}"] if steps else [])
        + _common_options(out, workers, threads, smoke)
    )
    result = {
        "env": env,
        "solver": key,
        "steps": n,
        "param": param,
        "seeds": [seeds[0], seeds[-1]],
        "command": command,
        "png": str(png),
        "rows": rows,
    }
    (out / f"ablate_{slug(env)}_{param}.json").write_text(json.dumps(result, indent=1))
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
    ax.set_title(f"{env}, {key}-{n}: ablation of {param} ({len(seeds)} episodes each)", fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    table = Table(title=f"falcon bench ablate {env} --param {param}")
    for h in ("value", "score", "success", "NFE", "NFE speedup"):
        table.add_column(h, justify="right")
    for r in rows:
        s = r["summary"]
        table.add_row(
            r["label"],
            f"{s['mean_score']:.3f}",
            f"{s['success_rate']:.0%}",
            f"{s['nfe_mean']:.1f}",
            f"{s['speedup']:.2f}x",
        )
    console.print(table)
    console.print(f"wrote {png} and {png.with_suffix('.json')}")
