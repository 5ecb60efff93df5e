"""The CLI skeleton: help, version, and the eval group."""

from pathlib import Path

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


def test_version_flag_prints_the_version_without_a_command():
    from falcon_cli import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"falcon {__version__}"


def test_train_names_a_missing_dataset_in_one_line(tmp_path):
    result = runner.invoke(app, ["train", "pusht", "--data", str(tmp_path / "missing.zarr")])
    assert result.exit_code == 2 and "dataset not found" in result.output and "Traceback" not in result.output


def test_results_are_standard_json_with_a_schema_version(tmp_path):
    import json

    from falcon_cli.common import RESULT_SCHEMA_VERSION, write_json

    path = tmp_path / "r.json"
    write_json(path, {"schema_version": RESULT_SCHEMA_VERSION, "jsd": float("nan")})
    assert json.loads(path.read_text(), parse_constant=lambda c: 1 / 0) == {"schema_version": 1, "jsd": None}


def test_blockpush_summaries_name_p1_and_p2():
    from falcon_cli.summary import summarize

    decision = {"nfe": 16, "latency_ms": 5.0, "source_step": None, "nfe_denoise": 16, "nfe_score": 0}
    decision |= {"score_batch": 0, "falcon_ms": 0.1, "score_net_ms": 0.0, "explored": False}
    episodes = [
        {"seed": s, "score": sc, "success": p2, "p1": p1, "p2": p2, "steps": 10, "wall_s": 1.0}
        | {"buffer_bytes": 0, "max_rss_mb": 1.0, "decisions": [decision]}
        for s, sc, p1, p2 in ((0, 1.0, True, True), (1, 0.49, True, False))
    ]
    s = summarize(episodes, 16)
    assert s["p1"] == 1.0 and s["p2"] == 0.5 == s["success_rate"]


def test_the_cli_imports_no_torch_until_a_command_runs():
    """`falcon --help` stays fast (under a second here): torch, zarr and the simulators load when a command needs
    them."""
    import subprocess
    import sys

    code = "import sys, falcon_cli.main; print(sorted({'torch', 'zarr', 'robosuite', 'pymunk'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_shadowing_envs_package_is_named(tmp_path):
    import os
    import subprocess
    import sys

    (tmp_path / "envs").mkdir()
    (tmp_path / "envs" / "__init__.py").write_text("")  # as PyPI's `envs` or a user's own folder would
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root)])}  # the other envs first
    code = "import falcon_cli.main"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert run.returncode != 0 and "not Falcon's envs package" in run.stderr and str(tmp_path) in run.stderr
