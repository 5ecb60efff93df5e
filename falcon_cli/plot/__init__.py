"""``falcon plot``: trajectory diversity from a symmetric start, Falcon's start points, and the mode frequencies;
one command per module."""

from __future__ import annotations

import typer

from .diversity import diversity
from .modes import modes
from .starts import starts

plot_app = typer.Typer(
    help="Plots: trajectory diversity (plain vs Falcon), Falcon's start points, mode frequencies.", no_args_is_help=True
)
plot_app.command("diversity")(diversity)
plot_app.command("starts")(starts)
plot_app.command("modes")(modes)

__all__ = ["plot_app"]
