"""``falcon bench``: plain vs Falcon vs equal-NFE and warm-start baselines on the bundled checkpoints; the compute
frontier (``frontier``), the paper-protocol comparison (``protocol``) and reuse along a training ladder
(``quality``).

For each env and base solver, five arms on the same seeds: the plain solver; Falcon with the checkpoint's
recommended parameters in the paper's scheme (``shift=False``) and time-aligned (``shift=True``); the same solver
with as many steps as the recommended Falcon arm's mean NFE ("equal-NFE"); and a warm start at that NFE (the
previous chunk shifted by T_a and noised to the timestep that leaves that many steps). Results go to JSON, PNG
plots and a generated ``BENCHMARKS.md``; every episode is logged as it ends, so an interrupted run resumes.

By concern: ``arms`` runs them, ``report`` renders tables and checks, ``plots`` draws, ``run``, ``ablate``,
``frontier``, ``protocol`` and ``quality`` are the commands.
"""

from __future__ import annotations

import typer
from typer.core import TyperGroup

from ..common import bundled_envs
from .ablate import ABLATE_PARAMS, ablate
from .arms import ARMS
from .frontier import frontier
from .protocol import protocol
from .quality import quality
from .report import ablation_markdown, paper_figure
from .run import parse_steps, run


class _DefaultRun(TyperGroup):
    """``falcon bench [ENV ...]`` runs the benchmark; ``falcon bench ablate ...`` the ablations."""

    def parse_args(self, ctx, args):
        if not args or (args[0] not in self.commands and args[0] not in ("--help", "-h")):
            args = ["run", *args]
        return super().parse_args(ctx, args)


bench_app = typer.Typer(
    cls=_DefaultRun,
    help="Benchmark: `falcon bench [ENV ...]` (five arms per solver, BENCHMARKS.md), `falcon bench ablate ENV`, "
    "`falcon bench frontier [ENV ...]` (success vs compute per env step), `falcon bench protocol [ENV ...]` and "
    "`falcon bench quality ENV --ckpt A --ckpt B ...` (reuse along a training ladder).",
)
bench_app.command("run")(run)
bench_app.command("ablate")(ablate)
bench_app.command("frontier")(frontier)
bench_app.command("protocol")(protocol)
bench_app.command("quality")(quality)

__all__ = ["ABLATE_PARAMS", "ARMS", "ablation_markdown", "bench_app", "bundled_envs", "paper_figure", "parse_steps"]
