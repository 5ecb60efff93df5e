"""The search: Optuna's TPE sampler proposes configurations, each runs on successively more validation seeds
(rungs), and is dropped as soon as it is worse than the reference on the same seeds (``paired``) or slower than
the incumbent, the fastest configuration already kept (it could no longer win).

Why this pruning rule and not successive halving: a trial can pass the early rungs and fail the constraint on the
last one, and halving ranks the trials that reached a rung by their compute there, those that later fail included.
On BlockPush (2026-12-22) the fast warm starts, 74-78% on 50 seeds against the reference's 92%, passed 5 and 15
seeds and made Optuna's ``SuccessiveHalvingPruner`` drop DDIM-3 and DDIM-4 plain at 5-15 seeds as ``slower``.
Against the incumbent, a candidate is stopped early only when it cannot win, and the price is small: running a
configuration costs about its compute, so a candidate faster than the incumbent costs less to finish than the
incumbent did. The reference is the first trial, so it is the first incumbent.

Why Optuna: its SQLite storage makes a study resumable and inspectable (every trial with its parameters, state and
intermediate values, ``optuna-dashboard`` can open it) and TPE handles the conditional space (Falcon's parameters
exist only when Falcon is on). What Optuna does not know, the success constraint on paired seeds and the
incumbent, is applied here before a trial reports its compute. A trial's record (its configuration, per-rung
summary and paired test, its verdict) is kept in the trial's user attributes, so the report is rebuilt from the
study alone.

A configuration the sampler proposes again is not run again and does not count as a new trial: it is told to Optuna
as failed (with the trial it repeats in ``repeat_of``), so TPE, which ignores failed trials, learns nothing false
from it, and the next proposal is drawn at random instead. Counted as a finished trial, a repeat of the incumbent
made TPE more certain of the incumbent with each one and propose it still more often: on PushT (2026-12-23) 200
trials held 67 configurations, the incumbent 80 times, and the trial cap ended a 90-minute study after 45 minutes.
Resumed with repeats skipped but TPE asked again after each, that study made 214 proposals in 32 s and 1 was new:
80 finished copies of the incumbent had made TPE all but certain of it.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ..bench.frontier import Point
from .paired import paired_check

MEASURES = {"wall": "policy_ms_per_step", "nfe": "nfe_per_step"}
KEPT = ("success_rate", "success_ci95", "nfe_per_step", "policy_ms_per_step", "nfe_mean", "latency_ms_p50")
KEPT_IF_THERE = ("reuse_rate", "nfe_score_mean")  # Falcon's: the final folds a Falcon that never reused into plain
# evaluate(point, seeds) -> (success per seed, in seed order; a summary with at least KEPT)
Evaluate = Callable[[Point, list[int]], tuple[list[bool], dict]]
# the sampler gave nothing new this many times in a row: the space near the incumbent is exhausted
REPEATS_IN_A_ROW = 200


@dataclass(frozen=True)
class SearchSettings:
    """How a study runs.

    Args:
        objective: ``wall`` (agent wall-clock per env step on this machine) or ``nfe`` (network calls per env step).
        rungs: cumulative seed counts of the rungs (``(5, 15, 50)``: 5 seeds, then 10 more, then 35 more).
        seed: the first validation seed; rung r runs seeds ``seed .. seed + rungs[r] - 1``.
        trials: new configurations to run in this call (a resumed study adds them to those it has; a repeat of a
            configuration already judged is not run and not counted).
        timeout_s: stop starting trials after this many seconds (None: no limit).
        margin: the success a winner may lose against the reference on the final rung (0.02: 2 points).
        alpha: level of the one-sided paired test that drops a candidate as worse at any rung.
        sampler_seed: the TPE sampler's seed.
    """

    objective: str = "wall"
    rungs: tuple[int, ...] = (5, 15, 50)
    seed: int = 200000
    trials: int = 60
    timeout_s: float | None = None
    margin: float = 0.02
    alpha: float = 0.05
    sampler_seed: int = 0

    def __post_init__(self) -> None:
        if self.objective not in MEASURES:
            raise ValueError(f"objective must be one of {', '.join(MEASURES)}, got {self.objective!r}")
        if not self.rungs or list(self.rungs) != sorted(set(self.rungs)) or self.rungs[0] < 1:
            raise ValueError(f"rungs must be increasing seed counts >= 1, got {self.rungs}")

    @property
    def measure(self) -> str:
        return MEASURES[self.objective]


def _optuna():
    try:
        import optuna
    except ImportError:
        import typer

        raise typer.BadParameter('falcon tune needs optuna: pip install ".[tune]"') from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def open_study(path: Path, name: str, settings: SearchSettings, known: Sequence[dict]) -> Any:
    """Create or resume the study in ``path`` (SQLite). A new study starts with the ``known`` configurations
    (trial parameters, e.g. the reference and the hand-tuned Falcon) enqueued. A trial that Ctrl-C stopped
    (``run_search`` marks it failed) or a kill left running (marked failed here) is enqueued again, once: its
    finished episodes are in the episode log, so it continues rather than restarts. A repeat is not."""
    optuna = _optuna()
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.TPESampler(seed=settings.sampler_seed, multivariate=True, group=True)
    pruner = optuna.pruners.NopPruner()  # run_search prunes, against the incumbent (see the module's docstring)
    study = optuna.create_study(
        storage=f"sqlite:///{path}", study_name=name, direction="minimize", sampler=sampler, pruner=pruner,
        load_if_exists=True,
    )  # fmt: skip
    if not study.trials:
        for params in known:
            study.enqueue_trial(params, skip_if_exists=True)
    state = optuna.trial.TrialState
    for t in study.get_trials(deepcopy=False, states=(state.RUNNING,)):  # the process was killed mid-trial
        study.tell(t.number, state=state.FAIL)
    alive = (state.COMPLETE, state.PRUNED, state.WAITING, state.RUNNING)
    seen = [t.params for t in study.get_trials(deepcopy=False, states=alive)]
    for t in study.get_trials(deepcopy=False, states=(state.FAIL,)):  # Ctrl-C (or a kill) ended it: run it again
        if t.params and t.params not in seen and "repeat_of" not in t.user_attrs:
            study.enqueue_trial(t.params, skip_if_exists=False)
            seen.append(t.params)
    return study


def run_search(
    study: Any,
    settings: SearchSettings,
    reference: Point,
    propose: Callable[[Any], Point],
    evaluate: Evaluate,
    on_trial: Callable[[], None] | None = None,
) -> dict:
    """Run ``settings.trials`` new configurations of ``study``: each proposes one (``propose(trial)``), runs it rung
    by rung beside the reference on the same seeds, and reports its compute per env step. Stops early at the
    timeout, or when the sampler has proposed only configurations already judged ``REPEATS_IN_A_ROW`` times in a row.

    A proposal that repeats a configuration already judged is told failed and not run; the next proposal is then
    drawn at random (Optuna's ``RandomSampler``) instead of asking TPE again, which would mostly repeat itself.

    Returns ``{"configurations": new ones run, "at_random": of those, drawn at random after a repeat, "repeats":
    proposals answered by an earlier trial, "stopped": "trials", "budget" or "repeats"}``.
    A trial that raises (Ctrl-C included) is told failed and the error propagates; ``open_study`` runs it again.
    """
    optuna = _optuna()
    state = optuna.trial.TrialState
    seeds = list(range(settings.seed, settings.seed + settings.rungs[-1]))
    reference_runs: dict[int, list[bool]] = {}

    def reference_success(n: int) -> list[bool]:
        if n not in reference_runs:
            reference_runs[n] = evaluate(reference, seeds[:n])[0]
        return reference_runs[n]

    def objective(trial: Any, point: Point) -> float:
        trial.set_user_attr("point", asdict(point))
        trial.set_user_attr("label", point.label)
        last = len(settings.rungs) - 1
        for r, n in enumerate(settings.rungs):
            success, summary = evaluate(point, seeds[:n])
            check = paired_check(success, reference_success(n), settings.margin, settings.alpha, final=r == last)
            compute = float(summary[settings.measure])
            kept = {k: summary[k] for k in KEPT} | {k: summary[k] for k in KEPT_IF_THERE if k in summary}
            record = {"seeds": n, "summary": kept, "paired": check.to_dict()}
            trial.set_user_attr(f"rung_{r}", record)
            trial.set_user_attr("rungs_run", r + 1)
            if not check.ok:
                worse = check.p_worse < settings.alpha
                trial.set_user_attr("verdict", "worse" if worse else f"more than {settings.margin:.0%} lost")
                raise optuna.TrialPruned()
            trial.report(compute, n)
            best = incumbent(study)
            if r < last and best is not None and compute >= best:
                trial.set_user_attr("verdict", "slower")
                raise optuna.TrialPruned()
        trial.set_user_attr("verdict", "kept")
        return compute

    judged = {
        _key(Point(**t.user_attrs["point"])): t.number
        for t in study.get_trials(deepcopy=False, states=(state.COMPLETE, state.PRUNED))
        if "point" in t.user_attrs
    }
    deadline = None if settings.timeout_s is None else time.monotonic() + settings.timeout_s
    tpe = study.sampler
    explore = optuna.samplers.RandomSampler(seed=settings.sampler_seed + len(study.trials))
    new = repeats = in_a_row = at_random = 0
    stopped = "trials"
    try:
        while new < settings.trials:
            if deadline is not None and time.monotonic() >= deadline:
                stopped = "budget"
                break
            if in_a_row >= REPEATS_IN_A_ROW:
                stopped = "repeats"
                break
            study.sampler = explore if in_a_row else tpe  # after a repeat, a draw at random: explore, not insist
            trial = study.ask()
            try:
                point = propose(trial)
                key = _key(point)
                if key in judged:
                    trial.set_user_attr("repeat_of", judged[key])
                    study.tell(trial, state=state.FAIL)
                    repeats, in_a_row = repeats + 1, in_a_row + 1
                    continue
                if study.sampler is explore:
                    trial.set_user_attr("proposed_by", "random")
                    at_random += 1
                value = objective(trial, point)
            except optuna.TrialPruned:
                study.tell(trial, state=state.PRUNED)
            except BaseException:
                study.tell(trial, state=state.FAIL)
                raise
            else:
                study.tell(trial, value)
            judged[key] = trial.number
            new, in_a_row = new + 1, 0
            if on_trial:
                on_trial()
    finally:
        study.sampler = tpe
    return {"configurations": new, "at_random": at_random, "repeats": repeats, "stopped": stopped}


def _key(point: Point) -> str:
    """The sampler a point runs, as the episode log identifies an arm (its label and setting name aside)."""
    return point.run_spec("", {}).key


def incumbent(study: Any) -> float | None:
    """The least compute of the trials kept so far (they passed every rung), or None before the first."""
    state = _optuna().trial.TrialState
    kept = [t.value for t in study.get_trials(deepcopy=False, states=(state.COMPLETE,)) if t.value is not None]
    return min(kept, default=None)


def trial_records(study: Any) -> list[dict]:
    """Every trial that ran, from the study alone: configuration, state, verdict, its last rung's record."""
    out = []
    for t in study.trials:
        if "point" not in t.user_attrs:
            continue  # failed before proposing, or a repeat
        runs = t.user_attrs.get("rungs_run", 0)
        last = t.user_attrs.get(f"rung_{runs - 1}") if runs else None
        out.append({
            "number": t.number,
            "state": t.state.name,
            "label": t.user_attrs["label"],
            "point": t.user_attrs["point"],
            "verdict": t.user_attrs.get("verdict", "failed" if t.state.name == "FAIL" else "running"),
            "rungs_run": runs,
            "value": t.value,
            "last_rung": last,
        })  # fmt: skip
    return out


def best_record(records: list[dict]) -> dict | None:
    """The kept trial with the least compute (ties: higher success, then the earlier trial); None if none kept."""
    kept = [r for r in records if r["verdict"] == "kept"]
    if not kept:
        return None
    return min(kept, key=lambda r: (r["value"], -r["last_rung"]["summary"]["success_rate"], r["number"]))


__all__ = [
    "MEASURES",
    "REPEATS_IN_A_ROW",
    "SearchSettings",
    "best_record",
    "incumbent",
    "open_study",
    "run_search",
    "trial_records",
]
