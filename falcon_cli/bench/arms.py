"""The benchmark's five arms for one env and base solver: plain, Falcon (paper scheme and time-aligned), equal-NFE
and the warm start at that NFE, all on the same seeds through the shared episode runner."""

from __future__ import annotations

import math
from pathlib import Path

from ..common import falcon_params
from ..registry import get_task
from ..runner import RunSpec, run_arm
from ..summary import summarize

ARMS = ("plain", "Falcon", "Falcon shift", "equal-NFE", "warm start")

# --smoke checks the pipeline, not the numbers: short episodes (16 steps: two decisions at T_a 8, so the second
# reuses), run in this process on one torch thread (spawning workers and loading the policy in them would cost more
# than the episodes), every solver at 4 steps. Simulator steps and network calls are most of a
# smoke run's time (robosuite: 17 ms a step).
SMOKE_EPISODES = 2
SMOKE_HORIZON = 16
SMOKE_STEPS = {"ddpm": 4, "ddim": 4, "dpmsolver++": 4}
SMOKE_TEXT = (
    f"{SMOKE_EPISODES} episodes of {SMOKE_HORIZON} steps, "
    + ", ".join(f"{k}-{v}" for k, v in SMOKE_STEPS.items())
    + ", in one process: checks the pipeline"
)


def falcon_arms(policy, solver: str, n: int) -> tuple[RunSpec, RunSpec, bool]:
    """Falcon in the paper's scheme and time-aligned, with the checkpoint's other recommended parameters.

    Returns both arms and whether the checkpoint recommends ``shift=True`` (that arm then sets equal NFE).
    """
    rec = falcon_params(policy, solver, {})
    literal = RunSpec(solver, n, {**rec, "shift": False}, "Falcon")
    shifted = RunSpec(solver, n, {**rec, "shift": True}, "Falcon shift")
    return literal, shifted, bool(rec["shift"])


def smoke_extra(smoke_steps: int | None, protocol: str = "success") -> dict:
    """The runner's per-arm extras: episodes cut at ``smoke_steps`` steps in a smoke run, and the protocol where it
    is not the default (so the episode logs of earlier default runs still resume).

    >>> smoke_extra(24), smoke_extra(None, "paper")
    ({'max_steps': 24}, {'protocol': 'paper'})
    """
    extra: dict = {"max_steps": smoke_steps} if smoke_steps else {}
    if protocol != "success":
        extra["protocol"] = protocol
    return extra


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
    protocol: str = "success",
) -> dict:
    """The five arms for one env and solver; returns {arm: summary} plus the equal-NFE step count."""
    extra = smoke_extra(smoke_steps, protocol)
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
