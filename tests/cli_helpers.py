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


def collect_train_eval(tmp_path, env: str, obs_dim: int, action_dim: int, max_steps: int) -> dict:
    """The pipeline on a tiny run: one expert demo collected, a 20-step net trained on it, one eval episode (which
    such a net fails, so it runs ``max_steps``). Returns the demo's arrays for env-specific checks."""
    import json

    from checkpoints import load_policy
    from falcon_cli.dataset import read_episodes
    from falcon_cli.registry import get_task
    from falcon_cli.summary import progress_keys

    data = tmp_path / f"{env}.zarr"
    result = run_ok(["collect", env, "--episodes", "1", "--out", str(data), "--workers", "1"])
    assert "expert success 1/1" in result.output
    arrays, ends, attrs = read_episodes(data, ("obs", "action"))
    assert arrays["obs"].shape == (int(ends[-1]), obs_dim) and arrays["action"].shape == (int(ends[-1]), action_dim)
    assert attrs["env"] == env and attrs["seeds"] == [0]
    ckpt = tmp_path / "ckpt"
    tiny = ["--steps", "20", "--batch-size", "16", "--down-dims", "16,32,64", "--embed-dim", "16", "--threads", "1"]
    run_ok(["train", env, "--data", str(data), "--out", str(ckpt), *tiny])
    policy = load_policy(ckpt)
    assert policy.config["env"] == env and (policy.obs_dim, policy.action_dim) == (obs_dim, action_dim)
    out = tmp_path / "eval.json"
    args = ["eval", env, "--ckpt", str(ckpt), "--episodes", "1", "--solver", "ddim", "--steps", "2"]
    report = run_ok([*args, "--workers", "1", "--threads", "1", "--json", str(out)]).output
    (episode,) = json.loads(out.read_text())["runs"][0]["episodes"]
    assert episode["steps"] == max_steps and not episode["success"]  # a 20-step policy does nothing useful
    if progress_keys(episode):  # the report has their rows and says what they mean (the caption, however wrapped)
        assert all(key in report for key in progress_keys(episode))
        assert "".join(get_task(env).success_rule.split()) in "".join(report.split())
    return arrays
