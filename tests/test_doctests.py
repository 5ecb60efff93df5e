"""The docstring examples of the modules below run as written (each is part of the module's documentation).

The core's (``wrappers/``) run through pytest's ``--doctest-modules`` (``pyproject.toml``); this file checks that the
test command collects every one of them, and runs the other packages' examples module by module."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

MODULES = [
    "envs",
    "envs.task_spec",
    "envs.blockpush",
    "envs.pusht",
    "envs.metaworld",
    "checkpoints.dp_loader",
    "checkpoints.config_schema",
    "falcon_cli.runner",
    "falcon_cli.pool",
    "falcon_cli.main",
    "checkpoints",
    "checkpoints.policy",
    "checkpoints.training",
    "falcon_cli.common",
    "falcon_cli.dataset",
    "falcon_cli.model_card",
    "falcon_cli.bench.run",
    "falcon_cli.bench.arms",
    "falcon_cli.bench.report",
    "falcon_cli.bench.frontier",
    "falcon_cli.bench.protocol",
    "falcon_cli.bench.quality",
    "falcon_cli.eval_command",
    "falcon_cli.tune.paired",
    "falcon_cli.tune.space",
    "falcon_cli.tune.record",
    "falcon_cli.tune.command",
    "envs.rendering",
    "envs.demo_recorder",
    "envs.tool_hang_expert",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, monkeypatch):
    monkeypatch.chdir(ROOT)  # examples name bundled checkpoints by relative path
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no example"
    assert result.failed == 0


def test_the_test_command_runs_every_example_of_the_core():
    """``pytest -q`` (the README's test command) collects the docstring examples of every ``wrappers`` module."""
    import tomllib

    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "--doctest-modules" in ini["addopts"].split() and "wrappers" in ini["testpaths"]
    with_examples = sorted(
        str(p.relative_to(ROOT)) for p in (ROOT / "wrappers").rglob("*.py") if ">>> " in p.read_text()
    )
    assert "wrappers/agent.py" in with_examples and len(with_examples) >= 10
    finder = doctest.DocTestFinder()
    for rel in with_examples:
        module = importlib.import_module(rel[:-3].replace("/", "."))
        assert any(t.examples for t in finder.find(module)), f"{rel}: its examples are not doctests"
