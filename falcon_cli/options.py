"""Every CLI option that more than one command takes, defined once (Typer's annotated options).

A command spells ``workers: Workers = 2``; the name, help text and checks of ``--workers`` live only here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from wrappers.solvers import SOLVER_CHOICES

from .registry import TEST_SEED_START


def _canonical_solver(name: str | None) -> str | None:
    """One parameter on purpose: Typer hands a callback with more parameters its context as well."""
    from .common import solver_key

    return None if name is None else solver_key(name)


SolverName = Annotated[
    str | None,
    typer.Option(callback=_canonical_solver, help=f"Base solver, one of {' | '.join(SOLVER_CHOICES)} (any case)."),
]
Steps = Annotated[
    int | None,
    typer.Option(min=1, help="Inference steps (default: every train step, 100, for DDPM; 16 for DDIM / DPM-Solver++)."),
]


def _existing_ckpt(path: Path | None) -> Path | None:
    """A ``--ckpt`` that does not exist ends the command as it is parsed (one line, exit 2): before ``--backend ray``
    starts or joins Ray, which would take seconds before the same error."""
    if path is not None and not path.exists():
        from .ui import console

        console.print(f"[bold red]error:[/] checkpoint not found: {path}")
        raise typer.Exit(code=2)
    return path


Ckpt = Annotated[Path | None, typer.Option(callback=_existing_ckpt, help="Checkpoint (default: the bundled one).")]
Episodes = Annotated[int, typer.Option(min=1, help="Episodes, on consecutive seeds from --seed.")]
Seed = Annotated[int, typer.Option(min=0, help=f"First seed (test seeds start at {TEST_SEED_START}).")]
Workers = Annotated[int, typer.Option(min=1, help="Episodes run in parallel (processes).")]
Threads = Annotated[
    int | None,
    typer.Option(min=1, help="torch threads per worker (default: cores / workers; 1 when other jobs share the CPU)."),
]
Backend = Annotated[
    str,
    typer.Option(
        callback=lambda v: v.lower(), help="Where episodes run: local (a process pool here) or ray (a Ray instance)."
    ),
]
Address = Annotated[
    str | None,
    typer.Option(
        help="With --backend ray: the Ray address (default: RAY_ADDRESS, else a local instance; auto: a running one)."
    ),
]
MetaWorldTask = Annotated[
    str | None, typer.Option("--task", help="MetaWorld task (with env metaworld), e.g. button-press-v3.")
]
ActionSteps = Annotated[
    int | None,
    typer.Option(min=1, help="T_a: actions executed per chunk (default: the checkpoint's; fewer = more closed-loop)."),
]

WarmStart = Annotated[
    int | None,
    typer.Option(
        min=1,
        help="Warm start instead of Falcon: each decision after the first restarts from the previous chunk, shifted "
        "and renoised, with this many solver steps (no scoring call).",
    ),
]


def _protocol(name: str) -> str:
    """``success`` or ``paper`` (any case), else a one-line error."""
    if name.lower() not in ("success", "paper"):
        raise typer.BadParameter(f"must be success or paper, got {name!r}")
    return name.lower()


Protocol = Annotated[
    str,
    typer.Option(
        callback=_protocol,
        help="success: episodes end at success (ours); paper: Diffusion Policy's runner, the task's fixed horizon "
        "and mean NFE over every decision of it.",
    ),
]

# Falcon's parameters (None: the checkpoint's recommended value)
Epsilon = Annotated[float | None, typer.Option(help="Falcon threshold (default: the checkpoint's).")]
Delta = Annotated[float | None, typer.Option(help="Exploration rate.")]
KMin = Annotated[int | None, typer.Option(help="Smallest train timestep scored.")]
BufferSize = Annotated[int | None, typer.Option(help="Latents kept per env.")]
Kappa = Annotated[float | None, typer.Option(help="Selection temperature.")]
Shift = Annotated[bool | None, typer.Option("--shift/--no-shift", help="Time-aligned reuse (our extension).")]
ScoreStride = Annotated[
    int | None, typer.Option(help="Score every s-th buffered noise level (cheaper scoring call; 1 = all, the paper's).")
]
MaxScored = Annotated[
    int | None, typer.Option(min=0, help="Score at most m latents, the least noisy at or above k_min (0 = all).")
]
RecentOnly = Annotated[
    bool | None,
    typer.Option("--recent-only/--all-decisions", help="Score only the previous decision's chain (our extension)."),
]
