"""The docstring examples of the modules below run as written (each is part of the module's documentation)."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

MODULES = [
    "envs",
    "envs.task_spec",
    "envs.blockpush",
    "envs.pusht",
    "envs.metaworld",
    "wrappers._lazy",
    "wrappers.solvers.registry",
    "wrappers.decision",
    "checkpoints.dp_loader",
    "checkpoints.config_schema",
    "falcon_cli.runner",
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
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])  # examples name bundled checkpoints by relative path
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no example"
    assert result.failed == 0
