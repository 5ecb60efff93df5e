"""``falcon eval ENV``: a checkpoint on an env, plain solver vs Falcon, with the NFE / speedup / success report.

``falcon eval metaworld --task T`` evaluates one MetaWorld task, ``--all`` every bundled one with a summary table.
"""

from __future__ import annotations

import importlib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from . import options as o
from .common import (
    FALCON_PARAMS,
    RESULT_SCHEMA_VERSION,
    check_action_steps,
    check_writable,
    checkpoint_for,
    falcon_params,
    load_checked,
    slug,
    solver_key,
    solver_steps,
    write_json,
)
from .eval_report import compare_modes, show
from .registry import METAWORLD_TASKS, TEST_SEED_START, env_name, envs_help, get_task
from .runner import PROTOCOLS, VIDEO_FORMATS, RunSpec, Video, move_aside, run_arm, use_backend
from .summary import summarize
from .tune.record import best_of
from .ui import console, progress_bar


@dataclass
class EvalOptions:
    """One `falcon eval` run's options (the CLI's, or a caller's): what to run, on which seeds, where to write.

    Falcon parameters left None take the checkpoint's recommended values.
    """

    ckpt: Path | None = None
    solver: str | None = None  # None: the checkpoint's tuned configuration (falcon tune --write), else DDPM
    steps: int | None = None
    falcon: bool | None = None  # None: Falcon on, unless the tuned configuration is a plain solver
    epsilon: float | None = None
    delta: float | None = None
    k_min: int | None = None
    buffer_size: int | None = None
    kappa: float | None = None
    shift: bool | None = None
    score_stride: int | None = None
    max_scored: int | None = None
    recent_only: bool | None = None
    action_steps: int | None = None
    warm_start: int | None = None  # steps: the warm-start arm instead of Falcon's
    protocol: str = "success"
    episodes: int = 50
    seed: int = TEST_SEED_START
    compare: bool = False
    json_path: Path | None = None
    resume: bool = False
    video: Path | None = None
    video_format: str = "gif"
    workers: int = 2
    threads: int | None = None

    def falcon_overrides(self) -> dict:
        """The Falcon parameters given on the command line (None: not given)."""
        return {k: getattr(self, k) for k in FALCON_PARAMS}


def tuned_defaults(opts: EvalOptions, policy: Any) -> EvalOptions:
    """``opts`` with what the user left unset resolved: without ``--solver``, the checkpoint's tuned configuration
    (``falcon tune --write``: solver, steps, T_a, Falcon on or off, the warm start's K) if it has one, else DDPM
    with Falcon on. ``--falcon`` over a tuned warm start runs Falcon on its base solver instead.

    >>> class P: config = {"tuning": {"best": {"kind": "plain", "solver": "ddim", "steps": 8, "action_steps": 4}}}
    >>> o = tuned_defaults(EvalOptions(), P())
    >>> o.solver, o.steps, o.action_steps, o.falcon
    ('ddim', 8, 4, False)
    >>> o = tuned_defaults(EvalOptions(solver="ddpm"), P())  # a solver given: the tuned record is not used
    >>> o.solver, o.steps, o.falcon
    ('ddpm', None, True)
    >>> P.config = {"tuning": {"best": {"kind": "warm start", "solver": "ddim", "steps": 16, "action_steps": 8,
    ...                                 "warm": {"steps": 4, "source": "chunk"}}}}
    >>> o = tuned_defaults(EvalOptions(), P())
    >>> o.solver, o.steps, o.falcon, o.warm_start
    ('ddim', 16, False, 4)
    """
    best = best_of(policy.config) if opts.solver is None else None
    if best is None:
        return replace(opts, solver=opts.solver or "ddpm", falcon=True if opts.falcon is None else opts.falcon)
    warm = best.warm["steps"] if best.warm and opts.falcon is not True else None
    return replace(
        opts,
        solver=best.solver,
        steps=opts.steps or best.steps,
        action_steps=opts.action_steps or best.action_steps,
        falcon=(best.falcon is not None) if opts.falcon is None else opts.falcon,
        warm_start=opts.warm_start or warm,
    )


def warm_start_arm(solver: str, steps: int, warm_steps: int, extra: dict) -> RunSpec:
    """The warm-start arm of ``--warm-start K``: every decision after the first restarts from the previous chunk,
    shifted by the executed actions and renoised, and runs the base solver's last ``K`` steps (no scoring call);
    a one-line error for ``K`` above the solver's steps.

    >>> warm_start_arm("ddim", 16, 2, {}).label
    'ddim-16 warm start 2'
    >>> try:
    ...     warm_start_arm("ddim", 16, 20, {})
    ... except typer.BadParameter as e:
    ...     print(e)
    --warm-start must be at most the solver's 16 steps, got 20
    """
    if warm_steps > steps:
        raise typer.BadParameter(f"--warm-start must be at most the solver's {steps} steps, got {warm_steps}")
    warm = {"steps": warm_steps, "source": "chunk"}
    return RunSpec(solver, steps, None, f"{solver}-{steps} warm start {warm_steps}", dict(extra), warm)


def run_eval(env: str, opts: EvalOptions) -> list[tuple[RunSpec, dict]]:
    """Run the arms of one `falcon eval ENV`, print the report, write the JSON; return (arm, summary) rows."""
    task = get_task(env)  # an unknown env or task is named before anything else
    if opts.protocol not in PROTOCOLS:
        raise typer.BadParameter(f"protocol must be one of {', '.join(PROTOCOLS)}, got {opts.protocol!r}")
    ckpt = checkpoint_for(env, opts.ckpt)
    policy = load_checked(env, ckpt)
    if opts.solver is None and (best := best_of(policy.config)) is not None:
        console.print(f"the checkpoint's tuned configuration (falcon tune --write): {best.label}")
    if opts.warm_start is not None:
        if opts.falcon:
            raise typer.BadParameter("--warm-start replaces Falcon: leave --falcon out (or give --no-falcon)")
        opts = replace(opts, falcon=False)
    opts = tuned_defaults(opts, policy)
    key = solver_key(opts.solver)
    n = solver_steps(key, policy, opts.steps)
    params = falcon_params(policy, key, opts.falcon_overrides())
    action_steps = opts.action_steps
    extra = {} if action_steps is None else {"action_steps": check_action_steps(policy, action_steps)}
    if opts.protocol != "success":  # absent for the default, so earlier episode logs still resume
        extra["protocol"] = opts.protocol
    plain = RunSpec(key, n, None, f"{key}-{n}", extra=dict(extra))
    if opts.warm_start is not None:
        arms = [plain] * opts.compare + [warm_start_arm(key, n, opts.warm_start, extra)]
    else:  # opts.falcon is resolved (True / False) by tuned_defaults
        arms = [plain] if opts.compare or not opts.falcon else []
        if opts.compare or opts.falcon:
            arms.append(RunSpec(key, n, params, f"{key}-{n} + Falcon", extra=dict(extra)))
    seeds = list(range(opts.seed, opts.seed + opts.episodes))
    json_path = opts.json_path
    log = Path(str(json_path) + ".episodes.jsonl") if json_path else Path(f"results/eval_{slug(env)}.episodes.jsonl")
    for path in (log, *([json_path] if json_path else [])):
        check_writable(path)  # before the run, not after it
    if opts.video:
        check_writable(opts.video / "probe", what="video folder")
        if opts.video_format not in VIDEO_FORMATS:
            choices = ", ".join(VIDEO_FORMATS)
            raise typer.BadParameter(f"--video-format must be one of {choices}, got {opts.video_format!r}")
        fmt = opts.video_format
        for module in ("imageio", *(("imageio_ffmpeg",) if fmt == "mp4" else ())):
            try:  # written by the workers; checked here, before any episode
                importlib.import_module(module)
            except ImportError:
                raise typer.BadParameter(f'--video {fmt} needs {module}: pip install ".[video]"') from None
    if not opts.resume and (moved := move_aside(log)):
        console.print(f"moved the earlier episode log {log} to {moved} (--resume continues a log instead)")
    rows, runs = [], []
    video = Video(str(opts.video), opts.video_format) if opts.video else None
    with progress_bar() as progress:
        for spec in arms:
            eps = run_arm(env, str(ckpt), spec, seeds, opts.workers, log, opts.resume, video, progress, opts.threads)
            summary = summarize(eps, n, task.modes)
            rows.append((spec, summary))
            run = {"solver": key, "steps": n, "falcon": spec.falcon, "summary": summary, "episodes": eps}
            runs.append(run | ({"warm_start": spec.warm} if spec.warm else {}))
    compared = None
    if task.modes and opts.compare:
        compared = compare_modes(runs[0]["episodes"], runs[1]["episodes"], task.modes)
    show(env, ckpt, rows, compared, opts.protocol)
    if action_steps is not None:
        console.print(f"T_a = {action_steps} actions per chunk (the checkpoint's: {policy.action_steps})")
    if opts.falcon and params:
        console.print(f"Falcon parameters: {params}")
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        record = {
            "schema_version": RESULT_SCHEMA_VERSION,
            "env": env,
            "checkpoint": str(ckpt),
            "seeds": [opts.seed, opts.seed + opts.episodes - 1],
            "action_steps": action_steps or policy.action_steps,
            "protocol": opts.protocol,
            "runs": runs,
            **({"modes_plain_vs_falcon": compared} if compared else {}),
        }
        write_json(json_path, record)
        console.print(f"wrote {json_path}")
    return rows


def _metaworld_all(opts: EvalOptions) -> None:
    """Every MetaWorld task with a bundled checkpoint: the report per task, then one table beside the paper."""
    from checkpoints import bundled

    tasks = [t for t in METAWORLD_TASKS if (bundled(f"metaworld/{t}") / "config.json").exists()]
    if not tasks:
        console.print("[bold red]error:[/] no MetaWorld checkpoint is bundled yet; use --task T --ckpt PATH")
        raise typer.Exit(code=2)
    results = {}
    for t in tasks:
        path = opts.json_path and opts.json_path.with_name(f"{opts.json_path.stem}_{t}{opts.json_path.suffix}")
        task_opts = EvalOptions(**{**asdict(opts), "json_path": path})
        results[t] = run_eval(f"metaworld/{t}", task_opts)
    table = Table(title="falcon eval metaworld --all")
    for col in ("task", "arm", "success", "NFE / decision", "NFE speedup", "paper DDIM-10+Falcon"):
        table.add_column(col, justify="left" if col in ("task", "arm") else "right")
    for t, rows in results.items():
        spec_paper = get_task(f"metaworld/{t}").paper_figure("ddim", 10)
        for spec, s in rows:
            paper = spec_paper.get("speedup") if spec.falcon else None
            table.add_row(
                t, spec.label, f"{s['success_rate']:.0%}", f"{s['nfe_mean']:.1f}", f"{s['speedup']:.2f}x",
                f"{paper:.2f}x" if paper else "-",
            )  # fmt: skip
    console.print(table)


def eval_command(
    env: Annotated[str, typer.Argument(help=f"Env: {envs_help()} (with --task T or --all).")],
    task_name: o.MetaWorldTask = None,
    all_tasks: Annotated[
        bool, typer.Option("--all", help="metaworld: every task with a bundled checkpoint, with one summary table.")
    ] = False,
    ckpt: o.Ckpt = None,
    solver: o.SolverName = None,
    steps: o.Steps = None,
    falcon: Annotated[
        bool | None,
        typer.Option("--falcon/--no-falcon", help="Use Falcon (else the plain solver); default: on, or as tuned."),
    ] = None,
    epsilon: o.Epsilon = None,
    delta: o.Delta = None,
    k_min: o.KMin = None,
    buffer_size: o.BufferSize = None,
    kappa: o.Kappa = None,
    shift: o.Shift = None,
    score_stride: o.ScoreStride = None,
    max_scored: o.MaxScored = None,
    recent_only: o.RecentOnly = None,
    action_steps: o.ActionSteps = None,
    warm_start: o.WarmStart = None,
    protocol: o.Protocol = "success",
    episodes: o.Episodes = 50,
    seed: o.Seed = TEST_SEED_START,
    compare: Annotated[
        bool, typer.Option(help="Run plain and Falcon (or the warm start) on the same seeds, side by side.")
    ] = False,
    json_path: Annotated[Path | None, typer.Option("--json", help="Write the full results as JSON here.")] = None,
    resume: Annotated[
        bool, typer.Option(help="Skip episodes already in the JSON-lines log and finish the run.")
    ] = False,
    video: Annotated[
        Path | None, typer.Option(help="Render every episode (headless) to a file in this folder (--video-format).")
    ] = None,
    video_format: Annotated[
        str, typer.Option(callback=lambda v: v.lower(), help="gif, or mp4 (H.264 through imageio-ffmpeg).")
    ] = "gif",
    workers: o.Workers = 2,
    threads: o.Threads = None,
    backend: o.Backend = "local",
    address: o.Address = None,
) -> None:
    """Evaluate a checkpoint on an env: mean score, success with 95% CI, NFE (denoise, scoring, total), speedup,
    decision latency, memory; --compare runs plain and Falcon side by side."""
    use_backend(backend, address, workers, threads)
    values = locals()
    opts = EvalOptions(**{f.name: values[f.name] for f in fields(EvalOptions)})
    if env == "metaworld" and all_tasks:
        if task_name:
            raise typer.BadParameter("give either --task T or --all")
        _metaworld_all(opts)
        return
    if all_tasks:
        raise typer.BadParameter(f"--all is for metaworld only, not {env}")
    run_eval(env_name(env, task_name), opts)
