"""The CLI skeleton: help, version, and the eval group."""

import torch
from typer.testing import CliRunner

from falcon_cli.main import app

runner = CliRunner()


def test_help_lists_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "version" in result.output and "eval" in result.output


def test_version_reports_torch():
    result = runner.invoke(app, ["version"])
    assert result.exit_code == 0
    assert torch.__version__ in result.output


def test_eval_group_explains_itself():
    result = runner.invoke(app, ["eval", "--help"])
    assert result.exit_code == 0
    assert "NFE" in result.output
