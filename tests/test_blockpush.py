"""BlockPush env and oracle."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from envs.blockpush import BlockPushEnv
from envs.blockpush_oracle import oracle_episode

VECTORS = {
    0: [0.40976, -0.13544, 1.8507, 0.30784, -0.26516, 2.88418, 0.51981, 0.20283, 0.07969, 0.28418, 0.19575, 0.01365],
    1: [0.38341, -0.1339, 3.14135, 0.49365, -0.25597, 1.65891, 0.52365, 0.20494, 0.06903, 0.27773, 0.19339, 0.03572],
    100000: [
        0.35751,
        -0.19752,
        2.07495,
        0.46191,
        -0.15638,
        2.18112,
        0.52491,
        0.19781,
        0.04236,
        0.27923,
        0.19471,
        0.10438,
    ],
}


@pytest.mark.parametrize("seed", sorted(VECTORS))
def test_reset_matches_original_draws(seed):
    obs, info = gym.make("falcon/BlockPush-v0").reset(seed=seed)
    blocks_targets = np.concatenate([obs[:6], obs[10:]])
    assert np.allclose(blocks_targets, VECTORS[seed], atol=1e-4)
    assert np.allclose(obs[6:10], [0.3, -0.4, 0.3, -0.4])
    assert all(info[k] == -1 for k in ("TARGET_0_0", "TARGET_1_1"))


def test_determinism_same_seed_same_actions():
    acts = np.random.default_rng(0).uniform(-0.03, 0.03, size=(80, 2))
    runs = []
    for _ in range(2):
        env = BlockPushEnv()
        env.reset(seed=5)
        runs.append(np.stack([env.step(a)[0] for a in acts]))
    assert np.array_equal(runs[0], runs[1])


def _place(env: BlockPushEnv, b0, b1) -> None:
    env.sim.set_state(np.array([0.2, -0.45]), [np.array([*b0, 0.0]), np.array([*b1, 0.0])])


def test_rewards_and_events_on_constructed_states():
    env = BlockPushEnv()
    env.reset(seed=0)
    t0, t1 = env.targets[0, :2], env.targets[1, :2]
    _place(env, t0 + 0.01, (0.4, -0.3))  # block 0 enters target 0
    _, r, done, _, info = env.step(np.zeros(2))
    assert r == pytest.approx(0.49) and not done and info["TARGET_0_0"] > 0 and info["entries"] == [(0, 0)]
    _, r, _, _, _ = env.step(np.zeros(2))
    assert r == 0.0  # each (block, target) entry pays once
    _place(env, t0, t1)  # block 1 joins target 1: both in different targets
    _, r, done, _, info = env.step(np.zeros(2))
    assert r == pytest.approx(0.51) and done and info["is_success"] and info["entries"] == [(0, 0), (1, 1)]


def test_both_blocks_in_one_target_is_not_success():
    env = BlockPushEnv()
    env.reset(seed=0)
    t0 = env.targets[0, :2]
    _place(env, t0 + [0.0, 0.025], t0 - [0.0, 0.025])
    _, r, done, _, info = env.step(np.zeros(2))
    assert r == pytest.approx(0.98) and done and not info["is_success"]


def test_workspace_clip_and_abs_action():
    env = BlockPushEnv()
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.array([0.1, -0.1]))
    assert np.allclose(obs[8:10], [0.70, -0.50])
    env = BlockPushEnv(abs_action=True)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.25, 0.1]))
    assert np.allclose(obs[8:10], [0.25, 0.1]) and np.allclose(obs[6:8], [0.25, 0.1])


def test_check_env():
    check_env(BlockPushEnv(render_mode="rgb_array"), skip_render_check=False)


def test_oracle_reaches_both_targets():
    for seed in (100000, 100001, 100002):
        ep = oracle_episode(seed)
        assert ep["success"] and len(ep["entries"]) == 2
        assert ep["entries"][0][0] in (0, 1)


def test_collect_blockpush_demos(tmp_path):
    from typer.testing import CliRunner

    from falcon_cli.dataset import read_episodes
    from falcon_cli.main import app

    out = tmp_path / "bp.zarr"
    result = CliRunner().invoke(app, ["collect", "blockpush", "--episodes", "3", "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    data, ends, attrs = read_episodes(out, ("obs", "action"))
    assert len(ends) == 3 and data["obs"].shape == (ends[-1], 16) and attrs["seeds"] == [0, 1, 2]


def _target_jumps(ep: dict) -> np.ndarray:
    """Per step, how far the commanded effector target moved beyond the recorded action (0 if executed as is)."""
    obs, act = ep["obs"], ep["action"]
    return np.linalg.norm(obs[1:, 8:10] - (obs[:-1, 8:10] + act[:-1]), axis=1)


def test_oracle_perturbation_executes_noise_but_records_clean_actions():
    from envs.blockpush_oracle import BlockPushOracle

    clean, noisy = oracle_episode(5), oracle_episode(5, noise=0.01, noise_prob=0.3)
    assert clean["mode"] == noisy["mode"]  # the env's rng (order draw) is untouched by the perturbation stream
    assert np.mean(_target_jumps(clean) > 1e-4) < 0.02  # only the workspace clip could move it
    jumps = _target_jumps(noisy) > 1e-4
    assert 0.2 < jumps.mean() < 0.4  # about noise_prob of the steps were perturbed
    env = BlockPushEnv()
    env.reset(seed=5)
    oracle = BlockPushOracle()
    oracle.reset(env.rng)
    replay = np.stack([oracle.act(o) for o in noisy["obs"]])
    np.testing.assert_allclose(replay, noisy["action"], atol=1e-7)  # labels = the oracle's clean action at each state
    assert noisy["success"]


def test_collect_noise_is_recorded_and_refused_where_unsupported(tmp_path):
    from typer.testing import CliRunner

    from falcon_cli.dataset import read_episodes
    from falcon_cli.main import app

    out = tmp_path / "bp.zarr"
    args = ["collect", "blockpush", "--episodes", "2", "--out", str(out), "--workers", "1", "--noise", "0.01"]
    result = CliRunner().invoke(app, [*args, "--seed", "10"])
    assert result.exit_code == 0, result.output
    _, _, attrs = read_episodes(out, ("obs",))
    assert attrs["perturbed"] == [{"seeds": [10, 11], "episodes": 2, "noise": 0.01, "prob": 0.3}]
    result = CliRunner().invoke(
        app, ["collect", "pusht", "--episodes", "1", "--out", str(tmp_path / "p.zarr"), "--noise", "1"]
    )
    assert result.exit_code != 0 and "not supported" in result.output


def test_collect_keeps_its_demos_when_a_top_up_batch_fails_and_stops_when_nothing_succeeds(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    import falcon_cli.collect as collect
    from falcon_cli.dataset import read_episodes
    from falcon_cli.main import app

    outcomes = iter([[True, False, True], [False], [True], [False, False]])  # each batch: the seeds' successes

    def fake_expert(episode_fn, seeds, workers, label):
        ok = next(outcomes)
        assert len(ok) == len(seeds)
        ep = {"obs": np.zeros((4, 16), np.float32), "action": np.zeros((4, 2), np.float32), "steps": 4}
        return [{**ep, "seed": s, "success": good} for s, good in zip(seeds, ok, strict=True)]

    monkeypatch.setattr(collect, "run_expert", fake_expert)
    out = tmp_path / "bp.zarr"
    result = CliRunner().invoke(app, ["collect", "blockpush", "--episodes", "3", "--out", str(out), "--seed", "10"])
    assert result.exit_code == 0, result.output
    assert "expert success 0/1" in result.output  # the top-up batch that failed did not end the run
    _, _, attrs = read_episodes(out, ("obs",))
    assert attrs["seeds"] == [10, 12, 14]
    result = CliRunner().invoke(app, ["collect", "blockpush", "--episodes", "2", "--out", str(tmp_path / "b.zarr")])
    assert result.exit_code == 1 and not (tmp_path / "b.zarr").exists()  # nothing succeeded: stop, write nothing
