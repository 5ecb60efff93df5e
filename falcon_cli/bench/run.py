"""``falcon bench [ENV ...]``: the five arms per env and base solver on the bundled checkpoints, the JSON, the
plots and a generated ``BENCHMARKS.md``; resumable from the per-env episode logs."""

from __future__ import annotations

import datetime
import json
import os
import shlex
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from ..common import (
    RESULT_SCHEMA_VERSION,
    bundled_envs,
    check_writable,
    load_checked,
    parse_solvers,
    slug,
    solver_key,
    write_json,
)
from ..options import Address, Backend, Protocol, Seed, Threads, Workers
from ..registry import TEST_SEED_START, get_task
from ..runner import use_backend
from ..ui import console, progress_bar
from .arms import ARMS, SMOKE_EPISODES, SMOKE_HORIZON, SMOKE_STEPS, SMOKE_TEXT, run_solver
from .plots import plot_env
from .report import HEADER, checks, machine_description, row_cells, write_markdown


def parse_steps(text: str, num_train_timesteps: int = 100) -> dict[str, int]:
    """``"ddim=10,dpmsolver=20"`` -> steps per solver, over the registry's defaults for a ``num_train_timesteps``
    schedule (every bundled checkpoint has 100: DDPM 100, DDIM 16, DPM-Solver++ 16).

    >>> parse_steps("ddim=10")
    {'ddpm': 100, 'ddim': 10, 'dpmsolver++': 16}
    """
    from wrappers.solvers import SOLVER_REGISTRY

    steps = {name: info.steps(num_train_timesteps) for name, info in SOLVER_REGISTRY.items()}
    for item in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = item.partition("=")
        try:
            key = solver_key(name)
        except typer.BadParameter:
            key = None
        if key is None or not value.strip().isdigit() or int(value) < 1:
            raise typer.BadParameter(f"--steps takes SOLVER=N pairs, e.g. ddim=10; got {item!r}")
        steps[key] = int(value)
    return steps


def summary_outputs(envs: list[str] | None, out: Path, summaries: Path, md: Path | None, smoke: bool):
    """The envs (checked; default: every bundled one), the summaries folder and the report of a command that
    commits summaries beside ``BENCHMARKS.md`` (``frontier``, ``protocol``); a smoke run keeps all in ``out``.
    Every output is checked before the first episode."""
    envs = envs or bundled_envs()
    for env in envs:
        get_task(env)
    if smoke and summaries == Path("benchmarks"):
        summaries = out
    md = md or (out / "BENCHMARKS.md" if smoke else Path("BENCHMARKS.md"))
    for path in (md, summaries / "probe.json", out / "probe.jsonl"):
        check_writable(path)
    return envs, summaries, md


def summary_options(out: Path, summaries: Path, md: Path, workers: int, threads: int | None, smoke: bool) -> list[str]:
    """The output and parallelism options of such a command, as its recorded command line shows them."""
    return (
        [f"--out {shlex.quote(str(out))}", f"--summaries {shlex.quote(str(summaries))}"]
        + [f"--md {shlex.quote(str(md))}", f"--workers {workers}"]
        + ([f"--threads {threads}"] if threads else [])
        + (["--smoke"] if smoke else [])
    )


def common_options(out: Path, workers: int, threads: int | None, smoke: bool) -> list[str]:
    """The output and parallelism options, as a recorded command line shows them."""
    return (
        [f"--out {shlex.quote(str(out))}", f"--workers {workers}"]
        + ([f"--threads {threads}"] if threads else [])
        + (["--smoke"] if smoke else [])
    )


def run(
    envs: list[str] | None = typer.Argument(None, help="Envs (default: every env with a bundled checkpoint)."),
    episodes: Annotated[int, typer.Option(min=1, help="Episodes per arm, on test seeds from --seed.")] = 50,
    seed: Seed = TEST_SEED_START,
    solvers: str = typer.Option("ddpm,ddim,dpmsolver", help="Comma-separated base solvers."),
    steps: str = typer.Option("", help="Solver steps, e.g. ddim=10 (default: ddpm=100, ddim=16, dpmsolver=16)."),
    out: Path = typer.Option(Path("results/bench"), help="Folder for JSON, episode logs and plots."),
    md: Path | None = typer.Option(None, help="Markdown report (default: BENCHMARKS.md, or OUT/ with --smoke)."),
    protocol: Protocol = "success",
    workers: Workers = 2,
    threads: Threads = None,
    backend: Backend = "local",
    address: Address = None,
    smoke: bool = typer.Option(
        False,
        help=f"Per arm {SMOKE_TEXT}.",
    ),
    fresh: bool = typer.Option(False, help="Delete earlier episode logs instead of resuming from them."),
) -> None:
    """Five arms per env and solver (plain, Falcon, Falcon shift, equal-NFE, warm start); resumable."""
    use_backend(backend, address, workers, threads)
    import torch

    from checkpoints import bundled

    envs = envs or bundled_envs()
    for env in envs:
        get_task(env)
    steps_for = parse_steps(steps)
    solver_keys = parse_solvers(solvers)
    episodes, smoke_steps = (SMOKE_EPISODES, SMOKE_HORIZON) if smoke else (episodes, None)
    if smoke:
        given = {solver_key(item.partition("=")[0]) for item in steps.split(",") if item.strip()}
        steps_for.update({k: v for k, v in SMOKE_STEPS.items() if k not in given})
        workers, threads = 1, threads or 1
    md_given = md is not None  # recorded, so the command reruns into the same report
    md = md or (out / "BENCHMARKS.md" if smoke else Path("BENCHMARKS.md"))
    seeds = list(range(seed, seed + episodes))
    for path in (out / "bench.json", md):
        check_writable(path)  # before hours of episodes, not after
    report = {
        "schema_version": RESULT_SCHEMA_VERSION,
        "command": " ".join(
            ["falcon bench", *envs, f"--episodes {episodes}", f"--seed {seed}", f"--solvers {solvers}"]
            + ([f"--steps {steps}"] if steps else [])
            + ([f"--protocol {protocol}"] if protocol != "success" else [])
            + ([f"--md {shlex.quote(str(md))}"] if md_given else [])
            + common_options(out, workers, threads, smoke)
        ),
        "date": datetime.date.today().isoformat(),
        "machine": machine_description(),
        "torch": torch.__version__,
        "threads": threads or max(1, (os.cpu_count() or 1) // max(1, workers)),
        "workers": workers,
        "seeds": seeds,
        "protocol": protocol,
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
            for key in solver_keys:
                n = steps_for[key]
                res = run_solver(
                    env, ckpt, policy, key, n, seeds, workers, log, smoke_steps, progress, threads, protocol
                )  # fmt: skip
                report["results"][env][key] = res
            plot = out / f"bench_{slug(env)}.png"
            plot_env(plot, env, report["results"][env])
            report["plots"][env] = str(plot)
    report["ablations"] = [json.loads(p.read_text()) for p in sorted(out.glob("ablate_*.json"))]
    write_json(out / "bench.json", report, indent=1)
    if md.parent.resolve() == out.resolve():
        write_markdown(md, report)
    else:  # the report's plots go to a folder beside it: benchmarks/ for BENCHMARKS.md
        assets = md.parent / md.stem.lower()
        assets.mkdir(parents=True, exist_ok=True)
        for plot in [*report["plots"].values(), *(a["png"] for a in report["ablations"] if a.get("png"))]:
            (assets / Path(plot).name).write_bytes(Path(plot).read_bytes())
        write_markdown(md, report, f"{assets.name}/")
    for env, per_solver in report["results"].items():
        table = Table(title=f"falcon bench {env}, {episodes} episodes per arm, {protocol} protocol")
        for h in HEADER:
            table.add_column(h, justify="right")
        for solver, res in per_solver.items():
            for arm in ARMS:
                table.add_row(*row_cells(f"{solver} {arm}", res[arm]["summary"], res["plain"]["summary"]))
        console.print(table)
        for solver, res in per_solver.items():
            for line in checks(env, solver, res):
                console.print(f"  {env} {solver}: {line}")
    console.print(f"wrote {out / 'bench.json'} and {md}")
