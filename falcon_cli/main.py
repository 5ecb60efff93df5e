"""``falcon``: the Typer app. Each command lives in its own module; this file only assembles them."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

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


# What Ctrl-C leaves behind, per command (the default: nothing to continue)
RESUME_HINTS = {
    "eval": "the episodes finished so far are in the run's episode log: the same command with --resume finishes it",
    "bench": "the episodes finished so far are in the episode logs: the same command continues them",
    "tune": "finished trials and episodes are kept: the same command resumes the study",
    "train": "the last checkpoint written (every --save-every steps) is in --out: --init continues from it",
    "collect": "nothing was written: the demos are saved when every episode has run",
}


def interruptible(command: Callable[..., Any], name: str) -> Callable[..., Any]:
    """``command`` with Ctrl-C ending in one line on stderr that says what was kept, and exit code 130 (the shell's
    128 + SIGINT), instead of Click's bare "Aborted!" or a traceback from inside a trial or an episode.

    >>> run = interruptible(lambda: (_ for _ in ()).throw(KeyboardInterrupt), "tune")
    >>> try:
    ...     run()
    ... except typer.Exit as stop:
    ...     print(stop.exit_code)
    130
    """

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except KeyboardInterrupt:
            hint = RESUME_HINTS.get(name.split()[0])
            typer.echo(f"\nfalcon {name}: interrupted" + (f"; {hint}" if hint else ""), err=True)
            raise typer.Exit(130) from None

    return run


app.command(name="eval", no_args_is_help=True)(interruptible(eval_command, "eval"))
for command in (collect, expert, train, tune, convert, version):
    app.command()(interruptible(command, command.__name__))
for group, sub in (("plot", plot_app), ("bench", bench_app)):
    for info in sub.registered_commands:
        name = info.name or info.callback.__name__.replace("_", "-")
        info.callback = interruptible(info.callback, f"{group} {name}")
    app.add_typer(sub, name=group)


if __name__ == "__main__":
    app()
