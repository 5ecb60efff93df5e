"""``falcon``: a Typer app; each env issue adds its commands to the ``eval`` group."""

from __future__ import annotations

import platform
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from . import __version__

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
eval_app = typer.Typer(
    help="Evaluate a checkpoint on a benchmark env (plain solver vs Falcon): NFE, speedup, latency, success.",
    no_args_is_help=True,
)
app.add_typer(eval_app, name="eval")
console = Console()


def _register() -> None:
    from .collect import collect, expert
    from .train import train

    app.command(help=collect.__doc__)(collect)
    app.command(help=expert.__doc__)(expert)
    app.command(help=train.__doc__)(train)
    from .eval_cmd import make_eval, make_metaworld_eval
    from .plots import plot_app
    from .registry import TASKS

    app.add_typer(plot_app, name="plot")
    from .bench import bench_app

    app.add_typer(bench_app, name="bench")
    for env in TASKS:
        cmd = make_eval(env)
        eval_app.command(name=env, help=cmd.__doc__)(cmd)
    cmd = make_metaworld_eval()
    eval_app.command(name="metaworld", help=cmd.__doc__)(cmd)


@app.command()
def version() -> None:
    """Print the versions of falcon, torch and Python, and torch's CPU thread count."""
    import torch

    table = Table(show_header=False, box=None)
    table.add_row("falcon", __version__)
    table.add_row("torch", f"{torch.__version__} ({torch.get_num_threads()} threads)")
    table.add_row("python", platform.python_version())
    table.add_row("cuda available", str(torch.cuda.is_available()))
    console.print(table)


_register()


@app.command()
def convert(
    src: Path = typer.Argument(..., help="A Diffusion Policy .ckpt (or one of our checkpoints)."),
    dst: Path = typer.Argument(..., help="Directory to write config.json + model.safetensors to."),
    half: bool = typer.Option(False, help="Store the weights as float16 (half the size; computed in float32)."),
    action_steps: int | None = typer.Option(
        None, help="Record this T_a (actions executed per chunk) as the checkpoint's default; the network is unchanged."
    ),
) -> None:
    """Convert a checkpoint to our safetensors + JSON format (read without running pickled code)."""
    import torch

    from checkpoints import load_policy, save_policy

    from .eval_cmd import check_action_steps

    policy = load_policy(src)
    config = {k: v for k, v in policy.config.items() if k != "format"}
    if action_steps is not None:
        config["action_steps"] = check_action_steps(policy, action_steps)
    save_policy(dst, config, policy.net, torch.float16 if half else torch.float32)
    console.print(
        f"wrote {dst} (env {policy.config.get('env')!r}, obs_dim {policy.obs_dim}, "
        f"action_dim {policy.action_dim}, horizon {policy.horizon})"
    )


if __name__ == "__main__":
    app()
