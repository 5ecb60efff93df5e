"""``falcon tune ENV``: the configuration with the least compute per env step that keeps the reference's success.

Searches solver x steps x T_a x Falcon on/off and Falcon's parameters on validation seeds (200000+; the test seeds
are for reporting), each candidate beside the reference (DDPM-100 plain unless ``--reference``) on the same seeds.
The study (``OUT/study.db``, Optuna SQLite) and the episode log (``OUT/episodes.jsonl``) make it resumable: run the
same command again after Ctrl-C and finished trials and episodes are kept. ``--write`` stores the winner in the
checkpoint's ``config.json`` (``falcon_cli.tune.record``).
"""

from __future__ import annotations

import datetime
import time
from pathlib import Path
from typing import Annotated

import typer

from .. import options as o
from ..common import check_writable, checkpoint_for, falcon_params, load_checked, slug, solver_key, write_json
from ..registry import get_task
from ..ui import console, progress_bar

VALIDATION_SEED_START = 200000
SMOKE = {"rungs": (1, 2), "trials": 3, "horizon": 16, "reference": "ddpm-10"}


def parse_reference(text: str) -> tuple[str, int]:
    """``SOLVER-STEPS`` (``ddpm-100``, ``ddim-16``) as (solver, steps); a one-line error otherwise.

    >>> parse_reference("DDPM-100"), parse_reference("dpmsolver-16")
    (('ddpm', 100), ('dpmsolver++', 16))
    """
    solver, _, steps = text.rpartition("-")
    if not solver or not steps.isdigit() or int(steps) < 1:
        raise typer.BadParameter(f"--reference must be SOLVER-STEPS such as ddpm-100 or ddim-16, got {text!r}")
    return solver_key(solver), int(steps)


def parse_rungs(text: str) -> tuple[int, ...]:
    """``5,15,50`` as increasing seed counts.

    >>> parse_rungs("5,15,50")
    (5, 15, 50)
    """
    try:
        rungs = tuple(int(v) for v in text.split(","))
    except ValueError:
        rungs = ()
    if not rungs or list(rungs) != sorted(set(rungs)) or rungs[0] < 1:
        raise typer.BadParameter(f"--rungs must be increasing seed counts such as 5,15,50, got {text!r}")
    return rungs


def tune(
    env: Annotated[str, typer.Argument(help="Env (pusht, blockpush, lift, can, square, metaworld/TASK).")],
    ckpt: o.Ckpt = None,
    objective: Annotated[
        str, typer.Option(help="What to minimize per env step: wall (agent ms, this machine) or nfe (network calls).")
    ] = "wall",
    budget_minutes: Annotated[float, typer.Option(min=0.1, help="Stop starting trials after this long.")] = 60.0,
    trials: Annotated[
        int,
        typer.Option(
            min=1, help="At most this many new configurations in this run (repeats are not rerun or counted)."
        ),
    ] = 200,
    reference: Annotated[
        str, typer.Option(help="The success to keep: SOLVER-STEPS, run plain at the checkpoint's T_a.")
    ] = "ddpm-100",
    seed: Annotated[
        int, typer.Option(min=VALIDATION_SEED_START, help="First validation seed (200000+; never the test seeds).")
    ] = VALIDATION_SEED_START,
    rungs: Annotated[
        str, typer.Option(help="Seeds per rung, cumulative (a trial stops at the first it fails).")
    ] = "5,15,50",
    out: Annotated[Path | None, typer.Option(help="Folder of the study, its episode log and report.")] = None,
    write: Annotated[bool, typer.Option(help="Store the winner in the checkpoint's config.json.")] = False,
    workers: o.Workers = 2,
    threads: o.Threads = None,
    backend: o.Backend = "local",
    address: o.Address = None,
    smoke: Annotated[
        bool,
        typer.Option(
            help=f"{SMOKE['trials']} trials on {SMOKE['rungs'][0]} then {SMOKE['rungs'][1]} seeds, "
            f"{SMOKE['horizon']}-step episodes, "
            "in one process: checks the pipeline."
        ),
    ] = False,
) -> None:
    """Find the fastest sampler configuration (plain or Falcon) that keeps the reference's success."""
    from ..runner import use_backend

    use_backend(backend, address, workers, threads)
    from checkpoints import checkpoint_digest

    from ..bench.arms import smoke_extra
    from ..bench.frontier import Point
    from ..bench.report import machine_description
    from ..runner import run_arm
    from ..summary import summarize
    from .final import TIE, finalists, run_final, winner_record
    from .record import write_tuning
    from .report import final_table, plot_trials, survivors_table
    from .search import REPEATS_IN_A_ROW, SearchSettings, best_record, open_study, run_search, trial_records
    from .space import in_space, params_of, suggest

    task = get_task(env)
    if objective not in ("wall", "nfe"):
        raise typer.BadParameter(f"--objective must be wall or nfe, got {objective!r}")
    ckpt = checkpoint_for(env, ckpt)
    policy = load_checked(env, ckpt)
    ref_solver, ref_steps = parse_reference(SMOKE["reference"] if smoke else reference)
    rung_seeds = SMOKE["rungs"] if smoke else parse_rungs(rungs)
    if smoke:
        trials, workers, threads = SMOKE["trials"], 1, threads or 1
    out = out or Path("results/tune") / slug(env)
    check_writable(out / "study.db", what="study")
    if write:
        check_writable(Path(ckpt) / "config.json", what="checkpoint config")
    settings = SearchSettings(
        objective=objective, rungs=rung_seeds, seed=seed, trials=trials, timeout_s=budget_minutes * 60
    )
    ta, k = policy.action_steps, len(policy.alphas_cumprod)
    ref_point = Point("plain", ref_solver, ref_steps, ta)
    recommended = {s: falcon_params(policy, s, {}) for s in ("ddpm", "ddim", "dpmsolver++")}
    hand = [Point("Falcon", s, n, ta, recommended[s], setting="hand-tuned") for s, n in (("ddim", 16), ("ddpm", k))]
    hand.append(Point("Falcon", "dpmsolver++", 16, ta, recommended["dpmsolver++"], setting="hand-tuned"))
    hand += [Point("warm start", "ddim", 16, ta, warm={"steps": w, "source": "chunk"}) for w in (2, 4)]
    known = [params_of(p) for p in [ref_point, *hand] if in_space(p, ta, k)]
    extra = smoke_extra(SMOKE["horizon"] if smoke else None)
    log = out / "episodes.jsonl"
    digest = checkpoint_digest(ckpt)
    name = f"{slug(env)}-{digest}-{objective}-{ref_solver}{ref_steps}-{seed}-{'_'.join(map(str, rung_seeds))}"
    name += "-smoke" if smoke else ""
    command = " ".join(
        ["falcon tune", env, f"--objective {objective}", f"--reference {ref_solver}-{ref_steps}", f"--seed {seed}"]
        + [f"--rungs {','.join(map(str, rung_seeds))}", f"--out {out}", f"--workers {workers}"]
        + ([f"--threads {threads}"] if threads else []) + (["--smoke"] if smoke else [])
    )  # fmt: skip
    study = open_study(out / "study.db", name, settings, known)
    with progress_bar() as progress:
        bar = progress.add_task(f"{env}: trials", total=trials)

        def evaluate(point: Point, seeds: list[int], log: Path = log) -> tuple[list[bool], dict]:
            before = set(progress.task_ids)
            spec = point.run_spec(env, extra)
            eps = run_arm(env, str(ckpt), spec, seeds, workers, log, True, None, progress, threads)
            for t in set(progress.task_ids) - before:
                progress.remove_task(t)  # one bar per arm would pile up over a study
            return [bool(e["success"]) for e in eps], summarize(eps, point.steps, task.modes)

        start = time.perf_counter()
        this_run = run_search(
            study, settings, ref_point,
            lambda trial: suggest(trial, recommended, ta, k), evaluate, on_trial=lambda: progress.advance(bar),
        )  # fmt: skip
        why = {
            "trials": f"--trials {trials} reached",
            "budget": f"--budget-minutes {budget_minutes:g} reached",
            "repeats": f"the sampler proposed only configurations already judged, {REPEATS_IN_A_ROW} times in a row",
        }[this_run["stopped"]]
        console.print(
            f"{env}: {this_run['configurations']} new configurations ({this_run['at_random']} drawn at random after "
            f"a repeat); {this_run['repeats']} proposals repeated one already judged (not rerun); stopped: {why}"
        )
        seeds = list(range(seed, seed + rung_seeds[-1]))
        ref_success, ref_summary = evaluate(ref_point, seeds)
        records = trial_records(study)
        for r in records:  # studies from before the fold kept no reuse_rate: the episode log has it
            rung = r["last_rung"]
            if r["verdict"] == "kept" and r["point"]["falcon"] and "reuse_rate" not in rung["summary"]:
                rung["summary"]["reuse_rate"] = evaluate(Point(**r["point"]), seeds[: rung["seeds"]])[1]["reuse_rate"]
        # the near-ties again, interleaved, in a log of their own (resumable; a study with more trials starts anew)
        final_log = out / f"final-{len(records)}.jsonl"
        candidates = finalists(records, TIE if objective == "wall" else 0.0)
        final = run_final(
            candidates, seeds, ref_success, lambda p, s: evaluate(p, s, final_log), settings.measure,
            settings.margin, settings.alpha,
        )  # fmt: skip
    best = winner_record(final)
    ref = {"label": ref_point.label, "summary": ref_summary}
    console.print(survivors_table(records, ref, best_record(records), objective))
    if final and final[0]["remeasured"]:
        console.print(final_table(final, ref, objective))
    summary = {
        "schema_version": 1,
        "env": env,
        "checkpoint": str(ckpt),
        "checkpoint_digest": digest,
        "command": command,
        "date": datetime.date.today().isoformat(),
        "machine": machine_description(),
        "objective": objective,
        "seeds": [seed, seed + rung_seeds[-1] - 1],
        "rungs": list(rung_seeds),
        "margin": settings.margin,
        "alpha": settings.alpha,
        "reference": ref,
        "trials": records,
        "search_best": best_record(records),
        "final": final,
        "best": best,
        "this_run": this_run | {"seconds": time.perf_counter() - start},
    }
    write_json(out / "tune.json", summary, indent=1)
    plot_trials(out / "tune.png", env, records, ref, best, objective)
    console.print(f"wrote {out / 'tune.json'}, {out / 'tune.png'} and the study {out / 'study.db'}")
    if best is None:
        console.print("no configuration kept the reference's success on every rung and in the final: nothing to write")
        return
    winner = Point(**best["point"])
    s = best["last_rung"]["summary"]
    console.print(
        f"winner: {winner.label}: success {s['success_rate']:.0%} (reference {ref_summary['success_rate']:.0%})"
    )
    if best["folded"]:
        console.print(f"  (trial {best['number']} was Falcon, but it reused no chunk: the winner is its plain solver)")
    if write:
        record = {k: summary[k] for k in ("objective", "seeds", "rungs", "margin", "date", "machine", "command")}
        record.update(reference=ref["label"], trials=len(records), kept=sum(r["verdict"] == "kept" for r in records))
        record["configurations"] = len({r["label"] for r in records})  # < trials: older studies ran repeats
        record["result"] = {k: s[k] for k in ("success_rate", "nfe_per_step", "policy_ms_per_step")}
        record["final"] = [
            {k: f[k] for k in ("label", "from_trial", "folded", "search_value", "value", "ok")} for f in final
        ]  # fmt: skip
        path = write_tuning(Path(ckpt), winner, record)
        console.print(f"wrote the winner into {path}; `falcon eval {env}` now runs it by default")


__all__ = ["parse_reference", "parse_rungs", "tune"]
