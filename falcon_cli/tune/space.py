"""The tuner's search space: every sampler configuration a checkpoint can run, plain ones included.

A configuration is a frontier ``Point`` (``falcon_cli.bench.frontier``): base solver and steps, T_a, and Falcon's
parameters or none. Optuna suggests one per trial (``suggest``); ``params_of`` turns a known configuration (the
reference, the checkpoint's hand-tuned Falcon) back into the trial parameters that name it, so it can be enqueued
and the search starts from what a user has today. Falcon's delta, kappa and distance stay at the checkpoint's
recommended values (the paper's defaults); epsilon, k_min, shift, buffer_size, score_stride and the CPU-aware
``max_scored`` and ``recent_only`` are searched. Without Falcon, a configuration is plain or the chunk warm start
(``warm_start`` K > 0: each decision after the first runs the solver's last K steps from the previous chunk, no
scoring call), the one reuse scheme above the plain frontier on some of our tasks (``BENCHMARKS.md``).
"""

from __future__ import annotations

from typing import Any

from wrappers.falcon import FalconConfig

from ..bench.frontier import PLAIN_STEPS, Point, replan_steps

EPSILON = (0.005, 1.0)  # log-uniform
K_MIN_STEP = 10
BUFFER_SIZES = (10, 50, 200)
SCORE_STRIDES = (1, 2)
MAX_SCORED = (0, 2, 4, 8)  # 0: every eligible latent (the CPU-aware cap of the scoring call otherwise)
WARM_STEPS = (0, 2, 4, 8)  # 0: plain; K >= the solver's steps is plain too (the whole grid from noise)
SOLVERS = tuple(PLAIN_STEPS)


def steps_choices(solver: str, train_steps: int) -> tuple[int, ...]:
    """The step counts searched for ``solver`` (the frontier's), those the schedule allows.

    >>> steps_choices("ddpm", 100), steps_choices("ddpm", 20)
    ((10, 25, 50, 100), (10,))
    """
    return tuple(n for n in PLAIN_STEPS[solver] if n <= train_steps)


def action_steps_choices(action_steps: int) -> tuple[int, ...]:
    """T_a searched: the checkpoint's, half of it and the replanning one (smaller = more closed-loop, more compute).

    >>> action_steps_choices(8), action_steps_choices(2)
    ((2, 4, 8), (1, 2))
    """
    return tuple(sorted({action_steps, max(1, action_steps // 2), replan_steps(action_steps)}))


def k_min_choices(train_steps: int) -> tuple[int, ...]:
    """k_min searched: 0, 10, ... up to 90 (below the schedule's length).

    >>> k_min_choices(100)
    (0, 10, 20, 30, 40, 50, 60, 70, 80, 90)
    """
    return tuple(range(0, min(90, train_steps - 1) + 1, K_MIN_STEP))


def suggest(trial: Any, recommended: dict[str, dict], action_steps: int, train_steps: int) -> Point:
    """One configuration for an Optuna ``trial``. ``recommended``: the checkpoint's Falcon parameters per solver
    (the fixed ones, delta, kappa, dist, are taken from there)."""
    solver = trial.suggest_categorical("solver", SOLVERS)
    steps = trial.suggest_categorical(f"steps_{solver}", steps_choices(solver, train_steps))
    ta = trial.suggest_categorical("action_steps", action_steps_choices(action_steps))
    if not trial.suggest_categorical("falcon", (False, True)):
        warm = trial.suggest_categorical("warm_start", WARM_STEPS)
        if 0 < warm < steps:
            return Point("warm start", solver, steps, ta, warm={"steps": warm, "source": "chunk"})
        return Point("plain", solver, steps, ta)
    params = dict(recommended[solver])
    params["epsilon"] = trial.suggest_float("epsilon", *EPSILON, log=True)
    params["k_min"] = trial.suggest_categorical("k_min", k_min_choices(train_steps))
    params["shift"] = trial.suggest_categorical("shift", (False, True))
    params["buffer_size"] = trial.suggest_categorical("buffer_size", BUFFER_SIZES)
    params["score_stride"] = trial.suggest_categorical("score_stride", SCORE_STRIDES)
    params["max_scored"] = trial.suggest_categorical("max_scored", MAX_SCORED)
    params["recent_only"] = trial.suggest_categorical("recent_only", (False, True))
    return Point("Falcon", solver, steps, ta, FalconConfig(**params).to_dict(), setting="tuned")


def params_of(point: Point) -> dict[str, Any]:
    """The trial parameters that make ``suggest`` return ``point`` (to enqueue a known configuration).

    >>> params_of(Point("plain", "ddpm", 100, 8))
    {'solver': 'ddpm', 'steps_ddpm': 100, 'action_steps': 8, 'falcon': False, 'warm_start': 0}
    >>> params_of(Point("warm start", "ddim", 16, 8, warm={"steps": 4, "source": "chunk"}))["warm_start"]
    4
    """
    out: dict[str, Any] = {
        "solver": point.solver,
        f"steps_{point.solver}": point.steps,
        "action_steps": point.action_steps,
        "falcon": point.falcon is not None,
    }
    if point.falcon is None:
        out["warm_start"] = point.warm["steps"] if point.warm else 0
    if point.falcon is not None:
        f = FalconConfig(**point.falcon)
        for k in ("epsilon", "k_min", "shift", "buffer_size", "score_stride", "max_scored", "recent_only"):
            out[k] = getattr(f, k)
    return out


def in_space(point: Point, action_steps: int, train_steps: int) -> bool:
    """Whether ``suggest`` can name ``point`` (a hand-tuned setting outside the grid is run, not enqueued).

    >>> in_space(Point("plain", "ddim", 16, 8), 8, 100), in_space(Point("plain", "ddim", 5, 8), 8, 100)
    (True, False)
    >>> in_space(Point("warm start", "ddim", 16, 8, warm={"steps": 3, "source": "chunk"}), 8, 100)
    False
    """
    ok = point.steps in steps_choices(point.solver, train_steps) and point.action_steps in action_steps_choices(
        action_steps
    )
    if point.warm is not None:
        ok = ok and point.warm.get("source", "chunk") == "chunk" and point.warm["steps"] in WARM_STEPS[1:]
        return ok and point.warm["steps"] < point.steps
    if point.falcon is None or not ok:
        return ok
    f = point.falcon
    return (
        EPSILON[0] <= f["epsilon"] <= EPSILON[1]
        and f["k_min"] in k_min_choices(train_steps)
        and f["buffer_size"] in BUFFER_SIZES
        and f.get("score_stride", 1) in SCORE_STRIDES
        and f.get("max_scored", 0) in MAX_SCORED
    )
