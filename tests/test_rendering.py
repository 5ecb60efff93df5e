"""Offscreen ``rgb_array`` rendering of the MuJoCo envs, and ``falcon eval --video`` as GIF and MP4."""

from __future__ import annotations

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest

import envs  # noqa: F401  (registers the envs)
from checkpoints import bundled
from envs.rendering import headless_gl
from envs.robomimic import RoboMimicEnv
from falcon_cli.runner import RunSpec, Video, run_episode

MUJOCO_ENVS = [("falcon/Lift-v0", {}), ("falcon/MetaWorld-v0", {"task": "drawer-open-v3"})]


@pytest.mark.parametrize("env_id, kwargs", MUJOCO_ENVS, ids=["robosuite", "metaworld"])
def test_mujoco_envs_render_the_scene_headless(env_id, kwargs):
    """A frame is [H, W, 3] uint8 of the size asked for, shows a scene (not one colour), and follows the sim."""
    env = gym.make(env_id, render_mode="rgb_array", render_size=64, **kwargs)
    env.reset(seed=100000)
    first = env.render()
    assert first.shape == (64, 64, 3) and first.dtype == np.uint8 and first.std() > 10
    for _ in range(10):
        env.step(np.ones(env.action_space.shape, np.float32))
    assert np.abs(env.render().astype(int) - first).mean() > 0.1  # the arm moved
    env.close()


def test_the_gl_backend_is_egl_unless_the_user_chose_one(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert headless_gl() == "egl"
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert headless_gl() == "osmesa"


def test_rendering_is_only_there_when_asked_for():
    env = gym.make("falcon/Lift-v0")
    env.reset(seed=0)
    assert env.render() is None and env.unwrapped.sim_env.has_offscreen_renderer is False
    with pytest.raises(ValueError, match=r"renders only \['rgb_array'\]"):
        RoboMimicEnv("lift", render_mode="depth_array")
    with pytest.raises(ValueError, match="no camera 'topdown'; its cameras: .*agentview"):
        gym.make("falcon/Lift-v0", render_mode="rgb_array", render_camera="topdown")


def test_rendering_does_not_change_the_episode():
    """The same seed and actions give the same observations with and without the offscreen renderer."""
    runs = []
    for mode in (None, "rgb_array"):
        env = gym.make("falcon/Lift-v0", render_mode=mode, render_size=32)
        obs = [env.reset(seed=100001)[0]]
        rng = np.random.default_rng(0)
        obs += [env.step(rng.uniform(-1, 1, 7))[0] for _ in range(15)]
        runs.append(np.array(obs))
        env.close()
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_an_episode_video_has_a_frame_per_env_step(tmp_path, fmt):
    spec = RunSpec("ddim", 2, None, "ddim-2 plain", {"max_steps": 12})
    ep = run_episode(("pusht", str(bundled("pusht")), spec.__dict__, 100000, 1, Video(str(tmp_path), fmt)))
    (path,) = tmp_path.iterdir()
    assert path.name == f"pusht_ddim-2-plain_100000.{fmt}"
    frames = iio.imread(path, index=None, **({"plugin": "FFMPEG"} if fmt == "mp4" else {}))
    assert len(frames) == ep["steps"] + 1 == 13  # the reset frame, then one per step
    assert frames.shape[-1] == 3 and frames.std() > 10


def test_an_unknown_video_format_is_a_usage_error(tmp_path):
    from typer.testing import CliRunner

    from falcon_cli.main import app

    args = ["eval", "pusht", "--episodes", "1", "--video", str(tmp_path / "v"), "--video-format", "avi"]
    result = CliRunner().invoke(app, [*args, "--json", str(tmp_path / "r.json")])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "--video-format must be one of gif, mp4, got 'avi'" in " ".join(result.output.replace("│", " ").split())
