"""``falcon``: the Typer app. Each command lives in its own module; this file only assembles them."""

from __future__ import annotations

import typer

from .bench import bench_app
from .collect import collect
from .convert import convert
from .eval_command import eval_command
from .expert import expert
from .plot import plot_app
from .train import train
from .tune.command import tune
from .version import version

app = typer.Typer(
    name="falcon",
    help=(
        "Falcon: fast visuomotor diffusion policies via partial denoising (ICML 2025), reference implementation.\n\n"
        "Evaluate chunked diffusion-policy checkpoints with the plain solvers (DDPM, DDIM, DPM-Solver++) and with "
        "Falcon's reuse of partially denoised action chunks, and report NFE, speedup, latency and success."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)


def _show_version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"falcon {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", is_eager=True, callback=_show_version, help="Print the version and exit."
    ),
) -> None:
    """Falcon: fast visuomotor diffusion policies via partial denoising (ICML 2025), reference implementation."""


app.command(name="eval", no_args_is_help=True)(eval_command)
for command in (collect, expert, train, tune, convert, version):
    app.command()(command)
app.add_typer(plot_app, name="plot")
app.add_typer(bench_app, name="bench")


if __name__ == "__main__":
    app()
