"""PushT env, expert and demo format."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401
from envs.pusht import GOAL_POSE, PushTEnv, coverage
from envs.pusht_expert import expert_episode
from falcon_cli.dataset import append_episodes, read_episodes

FIXTURES = Path(__file__).parents[2] / "shared" / "fixtures"


@pytest.mark.parametrize(
    "seed,obs,cov",
    [
        (0, [222, 97, 222.993827, 381.599036, 3.007999], 0.180783),
        (1, [87, 285, 158.162507, 357.180334, 5.970621], 0.000642),
        (100000, [235, 124, 299.612885, 145.201581, 5.378258], 0.0),
    ],
)
def test_reset_matches_diffusion_policy_test_vectors(seed, obs, cov):
    env = gym.make("falcon/PushT-v0")
    o, info = env.reset(seed=seed)
    assert np.allclose(o, obs, atol=1e-5)
    assert info["coverage"] == pytest.approx(cov, abs=1e-5)


def test_non_legacy_reset_places_origin_exactly():
    o, _ = PushTEnv(legacy=False).reset(seed=0)
    assert np.allclose(o[:4], [222, 97, 217, 292])


def test_same_seed_and_actions_give_the_same_trajectory():
    actions = np.random.default_rng(0).uniform(100, 400, size=(60, 2))
    runs = []
    for _ in range(2):
        env = PushTEnv()
        env.reset(seed=3)
        runs.append(np.stack([env.step(a)[0] for a in actions]))
    assert np.array_equal(runs[0], runs[1])


def test_coverage_reward_and_termination():
    assert coverage(GOAL_POSE) == pytest.approx(1.0)
    assert coverage(np.array([80.0, 80.0, 0.0])) == 0.0
    env = PushTEnv(legacy=False)  # the legacy order would rotate the T about its CoG, off the origin
    env.reset(options={"reset_to_state": [50, 50, *GOAL_POSE]}, seed=0)
    _, reward, terminated, truncated, info = env.step(np.array([50.0, 50.0]))
    assert reward == 1.0 and terminated and not truncated and info["is_success"]
    assert set(info) >= {"coverage", "is_success", "block_pose", "goal_pose", "pos_agent"}


def test_keypoint_layout_matches_fixture():
    kp = json.loads((Path(envs.__file__).with_name("pusht_keypoints.json")).read_text())["block_local_keypoints"]
    if (FIXTURES / "pusht_keypoints.json").exists():
        ref = json.loads((FIXTURES / "pusht_keypoints.json").read_text())["block_local_keypoints"]["values"]
        assert np.allclose(kp, ref)
    env = PushTEnv(obs_type="keypoints")
    obs, _ = env.reset(options={"reset_to_state": [100, 120, 256, 300, 0.0]}, seed=0)
    assert obs.shape == (40,)
    assert np.allclose(obs[:18].reshape(9, 2), np.array(kp) + [256, 300])  # angle 0: local + origin
    assert np.allclose(obs[18:20], [100, 120]) and np.all(obs[20:] == 1)


@pytest.mark.parametrize("obs_type", ["state", "keypoints"])
def test_check_env(obs_type):
    check_env(PushTEnv(obs_type=obs_type, render_mode="rgb_array"), skip_render_check=False)


def test_render_shape():
    env = PushTEnv(render_mode="rgb_array", render_size=96)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (96, 96, 3) and img.dtype == np.uint8 and img.std() > 10


def test_expert_succeeds_on_test_seeds():
    for seed in (100000, 100001):
        ep = expert_episode(seed)
        assert ep["success"] and ep["final_reward"] == 1.0, seed
        assert ep["action"].shape == (ep["steps"], 2) and ep["keypoint"].shape == (ep["steps"], 9, 2)


def test_zarr_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    eps = [
        {"state": rng.normal(size=(n, 5)).astype(np.float32), "action": rng.normal(size=(n, 2)).astype(np.float32)}
        for n in (5, 7, 3)
    ]
    path = tmp_path / "d.zarr"
    append_episodes(path, eps[:2], ("state", "action"), {"seeds": [0, 1]})
    append_episodes(path, eps[2:], ("state", "action"), {"seeds": [0, 1, 2]})
    data, ends, attrs = read_episodes(path, ("state", "action"))
    assert ends.tolist() == [5, 12, 15] and attrs["seeds"] == [0, 1, 2]
    assert np.array_equal(data["action"], np.concatenate([e["action"] for e in eps]))
