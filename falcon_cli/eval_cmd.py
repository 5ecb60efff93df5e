"""``falcon eval ENV``: a checkpoint on an env, plain solver vs Falcon, with the NFE / speedup / success report."""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from .evaluate import RunSpec, run_arm, summarize
from .modes import bootstrap_jsd, permutation_p
from .registry import TEST_SEED_START, cli_name, get_task
from .ui import console, progress_bar

SOLVER_NAMES = {"ddpm": "ddpm", "ddim": "ddim", "dpmsolver": "dpmsolver++", "dpmsolver++": "dpmsolver++"}
DEFAULT_STEPS = {"ddpm": 100, "ddim": 16, "dpmsolver++": 16}


def falcon_params(policy, solver: str, overrides: dict) -> dict:
    """The checkpoint's recommended Falcon parameters for ``solver``, with CLI overrides on top."""
    from wrappers import FalconConfig

    rec = (policy.recommended_falcon() or {}).get(solver, {})
    base = FalconConfig(**rec).to_dict()
    base.update({k: v for k, v in overrides.items() if v is not None})
    return FalconConfig(**base).to_dict()


def load_checked(env: str, ckpt: Path):
    """Load ``ckpt`` and refuse one made for another env or observation type (a clear message, exit code 2)."""
    from checkpoints import CheckpointError

    try:
        return _load_checked(env, ckpt)
    except CheckpointError as e:
        console.print(f"[bold red]error:[/] {e}")
        raise typer.Exit(code=2) from e


def _load_checked(env: str, ckpt: Path):
    from checkpoints import CheckpointError, load_policy

    task = get_task(env)
    policy = load_policy(ckpt)
    got_env, got_obs = policy.config.get("env"), policy.config.get("obs_type")
    if got_env != env or got_obs != task.obs_type:
        raise CheckpointError(
            f"{ckpt} was made for env {got_env!r} with {got_obs!r} observations, "
            f"but `falcon eval {env}` needs env {env!r} with {task.obs_type!r} observations"
        )
    if (policy.obs_dim, policy.action_dim) != (task.obs_dim, task.action_dim):
        raise CheckpointError(
            f"{ckpt} takes {policy.obs_dim}-dim observations and gives {policy.action_dim}-dim actions, "
            f"but {env} has {task.obs_dim}-dim observations and {task.action_dim}-dim actions"
        )
    return policy


def show(env: str, ckpt: Path, rows: list[tuple[RunSpec, dict]], compared: dict | None = None) -> None:
    """Print one column per arm (plain and Falcon side by side), one row per measure (modes where the env has them)."""
    task = get_task(env)
    table = Table(title=f"falcon eval {env} ({ckpt}), {rows[0][1]['episodes']} episodes")
    table.add_column("measure")
    for spec, _ in rows:
        table.add_column(spec.label, justify="right")
    plain = {spec.solver: s for spec, s in rows if spec.falcon is None}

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
        ("wall-clock speedup", wall),
        ("decision latency p50 / p95", lambda sp, s: f"{s['latency_ms_p50']:.0f} / {s['latency_ms_p95']:.0f} ms"),
        ("reuse / explore rate", lambda sp, s: f"{s['reuse_rate']:.0%} / {s['explore_rate']:.0%}"),
        ("episode wall time (sum)", lambda sp, s: f"{s['wall_s']:.0f} s"),
        ("Falcon buffer memory", lambda sp, s: f"{s['buffer_kb_max']:.1f} KB"),
        ("peak RSS", lambda sp, s: f"{s['peak_rss_mb']:.0f} MB"),
    ]
    if "p1" in rows[0][1]:
        measures.insert(1, ("p1", lambda sp, s: f"{s['p1']:.0%}"))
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


def check_action_steps(policy, action_steps: int) -> int:
    """``action_steps`` if the policy's horizon can execute that many per chunk, else a clear --action-steps error."""
    from wrappers import FalconInputError, PolicySpec

    try:
        PolicySpec.of(policy, action_steps)
    except FalconInputError as e:
        raise typer.BadParameter(f"--action-steps {action_steps}: {e}") from None
    return action_steps


def _options(
    ckpt: Path | None = typer.Option(None, help="Checkpoint (default: the bundled one)."),
    solver: str = typer.Option("ddpm", help="ddpm | ddim | dpmsolver"),
    steps: int | None = typer.Option(None, help="Inference steps (default: 100 for DDPM, 16 otherwise)."),
    falcon: bool = typer.Option(True, "--falcon/--no-falcon", help="Use Falcon (else the plain solver)."),
    epsilon: float | None = typer.Option(None, help="Falcon threshold (default: the checkpoint's)."),
    delta: float | None = typer.Option(None, help="Exploration rate."),
    k_min: int | None = typer.Option(None, help="Smallest train timestep scored."),
    buffer_size: int | None = typer.Option(None, help="Latents kept per env."),
    kappa: float | None = typer.Option(None, help="Selection temperature."),
    shift: bool | None = typer.Option(None, "--shift/--no-shift", help="Time-aligned reuse (our extension)."),
    score_stride: int | None = typer.Option(
        None, help="Score every s-th buffered noise level (cheaper scoring call; 1 = all, the paper's)."
    ),
    action_steps: int | None = typer.Option(
        None, help="T_a: actions executed per chunk (default: the checkpoint's; fewer = more closed-loop)."
    ),
    episodes: int = typer.Option(50, help="Episodes, on consecutive seeds from --seed."),
    seed: int = typer.Option(TEST_SEED_START, help="First test seed."),
    compare: bool = typer.Option(False, help="Run plain and Falcon on the same seeds, side by side."),
    json_path: Path | None = typer.Option(None, "--json", help="Write the full results as JSON here."),
    resume: bool = typer.Option(False, help="Skip episodes already in the JSON-lines log and finish the run."),
    video: Path | None = typer.Option(None, help="Write a GIF per episode to this folder."),
    workers: int = typer.Option(2, help="Episodes run in parallel (processes)."),
    threads: int | None = typer.Option(
        None, help="torch threads per worker (default: cores / workers; 1 when other jobs share the CPU)."
    ),
) -> None:
    """The options every `falcon eval ENV` takes (their signature; the body is run_eval)."""


def run_eval(
    env: str,
    ckpt: Path | None,
    solver: str,
    steps: int | None,
    falcon: bool,
    epsilon: float | None,
    delta: float | None,
    k_min: int | None,
    buffer_size: int | None,
    kappa: float | None,
    shift: bool | None,
    score_stride: int | None,
    action_steps: int | None,
    episodes: int,
    seed: int,
    compare: bool,
    json_path: Path | None,
    resume: bool,
    video: Path | None,
    workers: int,
    threads: int | None,
) -> list[tuple[RunSpec, dict]]:
    """Run the arms of one `falcon eval ENV`, print the report, write the JSON; return (arm, summary) rows."""
    from checkpoints import bundled

    task = get_task(env)  # an unknown env or task is named before anything else
    if ckpt is None and not (bundled(env) / "config.json").exists():
        name = cli_name(env)
        dp = "" if env.startswith("metaworld/") else f", or a Diffusion Policy {env}_lowdim .ckpt"
        console.print(
            f"[bold red]error:[/] no checkpoint is bundled for {name} yet; pass --ckpt (ours{dp}), "
            f"or make one with `falcon collect {name}` and `falcon train {name}`"
        )
        raise typer.Exit(code=2)
    ckpt = ckpt or bundled(env)
    key = SOLVER_NAMES.get(solver.lower())
    if key is None:
        raise typer.BadParameter(f"--solver must be ddpm, ddim or dpmsolver, got {solver!r}")
    policy = load_checked(env, ckpt)
    n = steps or DEFAULT_STEPS[key]
    params = falcon_params(
        policy,
        key,
        {
            "epsilon": epsilon,
            "delta": delta,
            "k_min": k_min,
            "buffer_size": buffer_size,
            "kappa": kappa,
            "shift": shift,
            "score_stride": score_stride,
        },
    )
    extra = {} if action_steps is None else {"action_steps": check_action_steps(policy, action_steps)}
    arms = []
    if compare or not falcon:
        arms.append(RunSpec(key, n, None, f"{key}-{n}", extra=dict(extra)))
    if compare or falcon:
        arms.append(RunSpec(key, n, params, f"{key}-{n} + Falcon", extra=dict(extra)))
    seeds = list(range(seed, seed + episodes))
    log = Path(str(json_path) + ".episodes.jsonl") if json_path else Path(f"results/eval_{env}.episodes.jsonl")
    log.parent.mkdir(parents=True, exist_ok=True)
    if not resume and log.exists():
        log.unlink()
    rows, runs = [], []
    progress = progress_bar()
    with progress:
        for spec in arms:
            eps = run_arm(
                env, str(ckpt), spec, seeds, workers, log, resume, str(video) if video else None, progress, threads
            )
            summary = summarize(eps, n, task.modes)
            rows.append((spec, summary))
            runs.append({"solver": key, "steps": n, "falcon": spec.falcon, "summary": summary, "episodes": eps})
    compared = compare_modes(runs[0]["episodes"], runs[1]["episodes"], task.modes) if task.modes and compare else None
    show(env, ckpt, rows, compared)
    if action_steps is not None:
        console.print(f"T_a = {action_steps} actions per chunk (the checkpoint's: {policy.action_steps})")
    if falcon and params:
        console.print(f"Falcon parameters: {params}")
    if json_path:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(
            json.dumps(
                {
                    "env": env,
                    "checkpoint": str(ckpt),
                    "seeds": [seed, seed + episodes - 1],
                    "action_steps": action_steps or policy.action_steps,
                    "runs": runs,
                    **({"modes_plain_vs_falcon": compared} if compared else {}),
                }
            )
        )
        console.print(f"wrote {json_path}")
    return rows


def make_eval(env: str):
    """The `falcon eval ENV` command."""

    def command(**options) -> None:
        run_eval(env, **options)

    command.__signature__ = inspect.signature(_options, eval_str=True)
    command.__doc__ = (
        f"Evaluate a checkpoint on {env}: mean score, success with 95% CI, NFE (denoise, scoring, "
        "total), speedup, decision latency, memory; --compare runs plain and Falcon side by side."
    )
    return command


def make_metaworld_eval():
    """`falcon eval metaworld --task T` (one task) or `--all` (every task with a bundled checkpoint, one table)."""
    from .registry import METAWORLD_TASKS, PAPER_METAWORLD_DDIM10

    def command(task_name: str | None = None, all_tasks: bool = False, **options) -> None:
        from checkpoints import bundled

        if all_tasks == bool(task_name):
            raise typer.BadParameter("give either --task T or --all")
        tasks = [t for t in METAWORLD_TASKS if (bundled(f"metaworld/{t}") / "config.json").exists()]
        if task_name:
            tasks = [task_name]
        elif not tasks:
            console.print("[bold red]error:[/] no MetaWorld checkpoint is bundled yet; use --task T --ckpt PATH")
            raise typer.Exit(code=2)
        json_path = options.pop("json_path")
        results = {}
        for t in tasks:
            path = (
                json_path.with_name(f"{json_path.stem}_{t}{json_path.suffix}") if json_path and all_tasks else json_path
            )
            results[t] = run_eval(f"metaworld/{t}", json_path=path, **options)
        if all_tasks:
            table = Table(title="falcon eval metaworld --all")
            for col in ("task", "arm", "success", "NFE / decision", "NFE speedup", "paper DDIM-10+Falcon"):
                table.add_column(col, justify="left" if col in ("task", "arm") else "right")
            for t, rows in results.items():
                for spec, s in rows:
                    paper = PAPER_METAWORLD_DDIM10.get(t) if spec.falcon else None
                    table.add_row(
                        t, spec.label, f"{s['success_rate']:.0%}", f"{s['nfe_mean']:.1f}", f"{s['speedup']:.2f}x",
                        f"{paper:.2f}x" if paper else "-",
                    )  # fmt: skip
            console.print(table)

    task_opt = inspect.Parameter(
        "task_name",
        inspect.Parameter.KEYWORD_ONLY,
        default=typer.Option(None, "--task", help="MetaWorld v3 task, e.g. button-press-v3."),
        annotation=str | None,
    )
    all_opt = inspect.Parameter(
        "all_tasks",
        inspect.Parameter.KEYWORD_ONLY,
        default=typer.Option(False, "--all", help="Every task with a bundled checkpoint, with one summary table."),
        annotation=bool,
    )
    params = [
        p.replace(kind=inspect.Parameter.KEYWORD_ONLY)
        for p in inspect.signature(_options, eval_str=True).parameters.values()
    ]
    command.__signature__ = inspect.Signature([task_opt, all_opt, *params])
    command.__doc__ = (
        "Evaluate a checkpoint on one MetaWorld v3 task (--task) or on every bundled one (--all): the `falcon eval` "
        "report per task, and with --all one table of success and NFE per task beside the paper's DDIM-10 speedups."
    )
    return command
