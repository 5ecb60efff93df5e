"""The CLI runner the end-to-end tests share: run ``falcon ARGS`` in-process and require success."""

from __future__ import annotations

from typer.testing import CliRunner

from falcon_cli.main import app

runner = CliRunner()


def run_ok(args: list[str]):
    """Invoke ``falcon`` with ``args``; fail with its output if the exit code is not 0."""
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result
