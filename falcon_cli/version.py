"""``falcon version``: the versions a bug report needs."""

from __future__ import annotations

import platform

from rich.table import Table

from . import __version__
from .ui import console


def version() -> None:
    """Print the versions of falcon, torch and Python, and torch's CPU thread count."""
    import torch

    table = Table(show_header=False, box=None)
    table.add_row("falcon", __version__)
    table.add_row("torch", f"{torch.__version__} ({torch.get_num_threads()} threads)")
    table.add_row("python", platform.python_version())
    table.add_row("cuda available", str(torch.cuda.is_available()))
    console.print(table)
