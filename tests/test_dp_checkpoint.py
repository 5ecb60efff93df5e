"""Original Diffusion Policy checkpoints: safe loading, parity with the reference code, conversion, errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from checkpoints import CheckpointError, load_policy
from checkpoints.dp_loader import read_dp_checkpoint
from falcon_cli.main import app
from wrappers import make_solver, sample_chunk

FIXTURE = Path(__file__).parents[2] / "shared" / "fixtures" / "dp_lowdim"
CKPT = FIXTURE / "epoch=0000-test_mean_score=0.000.ckpt"
runner = CliRunner()

if not CKPT.exists():
    if os.environ.get("CI") == "true":
        raise FileNotFoundError(f"CI needs the Diffusion Policy fixture at {FIXTURE}")
    pytest.skip("Diffusion Policy fixture not present", allow_module_level=True)


@pytest.fixture(scope="module")
def policy():
    return load_policy(CKPT)


@pytest.fixture(scope="module")
def ref():
    return np.load(FIXTURE / "reference_io.npz")


def test_network_output_matches_reference(policy, ref):
    with torch.no_grad():
        eps = policy.net(
            torch.from_numpy(ref["eps_in_trajectory"]),
            torch.from_numpy(ref["eps_in_timestep"]),
            torch.from_numpy(ref["eps_in_global_cond"]),
        )
    assert np.abs(eps.numpy() - ref["eps_out"]).max() <= 1e-5
    assert np.abs(eps.numpy() - ref["eps_out_non_ema"]).max() > 0.1  # the EMA weights were picked


def test_normalizer_and_protocol(policy, ref):
    assert np.allclose(policy.obs_normalizer.scale.numpy(), ref["normalizer_obs_scale"])
    assert np.allclose(policy.action_normalizer.offset.numpy(), ref["normalizer_action_offset"])
    assert (policy.obs_steps, policy.horizon, policy.action_steps, policy.action_start) == (2, 16, 8, 1)
    obs = torch.from_numpy(ref["eps_in_obs_raw"])
    cond = policy.normalize_obs(obs).reshape(4, 40)
    assert np.allclose(cond.numpy(), ref["eps_in_global_cond"], atol=1e-6)


def test_ddim_sample_matches_reference(policy, ref):
    solver = make_solver("ddim", policy.alphas_cumprod, 10, clip_sample=True, set_alpha_to_one=True, steps_offset=0)
    assert solver.timesteps.tolist() == ref["ddim_timesteps"].tolist()
    assert np.allclose(policy.alphas_cumprod.numpy(), ref["ddpm_alphas_cumprod"])
    obs = policy.normalize_obs(torch.from_numpy(ref["obs"]))
    latents = sample_chunk(policy, obs, solver, init_latents=torch.from_numpy(ref["init_noise"]))
    pred = policy.unnormalize_action(latents)
    norm_ref = policy.action_normalizer.normalize(torch.from_numpy(ref["action_pred"]))
    assert (latents - norm_ref).abs().max() <= 1e-4
    assert np.abs(pred.numpy() - ref["action_pred"]).max() / 512 <= 1e-4
    start = policy.action_start
    assert np.abs(pred[:, start : start + 8].numpy() - ref["action"]).max() / 512 <= 1e-4


def test_malicious_pickle_is_refused_before_it_runs(tmp_path):
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    bad = tmp_path / "evil.ckpt"
    torch.save({"cfg": Evil(), "state_dicts": {}, "pickles": {}}, bad)
    with pytest.raises(CheckpointError, match=r"refused to load (posix|os|nt)\.system"):
        load_policy(bad)
    assert not marker.exists()
    # the inner dill `pickles` bytes are restricted too
    import pickle

    payload = read_dp_checkpoint(CKPT)
    payload["pickles"] = {"global_step": pickle.dumps(Evil())}
    sneaky = tmp_path / "sneaky.ckpt"
    torch.save(payload, sneaky)
    with pytest.raises(CheckpointError, match="pickles"):
        load_policy(sneaky)
    assert not marker.exists()


def _resave(payload: dict, path: Path) -> Path:
    import pickle

    payload = {**payload, "pickles": {k: pickle.dumps(v) for k, v in payload["pickles"].items()}}
    torch.save(payload, path)
    return path


def test_truncated_and_wrong_task_files_give_clear_errors(tmp_path):
    data = CKPT.read_bytes()
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match="corrupt|truncated"):
        load_policy(cut)
    payload = read_dp_checkpoint(CKPT)
    payload["cfg"]["task_name"] = "blockpush_lowdim_seed"
    other = _resave(payload, tmp_path / "blockpush.ckpt")
    result = runner.invoke(app, ["eval", "pusht", "--ckpt", str(other), "--episodes", "1"])
    assert result.exit_code == 2 and "made for env 'blockpush'" in " ".join(result.output.split())
    # on the env its task names, the dims are checked: this net takes PushT's 20-dim keypoint observations
    result = runner.invoke(app, ["eval", "blockpush", "--ckpt", str(other), "--episodes", "1"])
    text = " ".join(result.output.split())
    assert result.exit_code == 2 and "takes 20-dim observations" in text and "blockpush has 16-dim" in text
    payload["cfg"]["task_name"] = "square_lowdim"  # RoboMimic tasks map onto our robosuite envs, dims checked
    result = runner.invoke(app, ["eval", "square", "--ckpt", str(_resave(payload, tmp_path / "sq.ckpt"))])
    text = " ".join(result.output.split())
    assert result.exit_code == 2 and "square has 23-dim observations and 7-dim actions" in text
    payload["cfg"]["task_name"] = "blockpush_lowdim_seed_abs"
    assert load_policy(_resave(payload, tmp_path / "abs.ckpt")).config["abs_action"] is True
    payload["cfg"]["obs_as_global_cond"] = False
    payload["cfg"]["policy"]["obs_as_global_cond"] = False
    inpaint = _resave(payload, tmp_path / "inpaint.ckpt")
    with pytest.raises(CheckpointError, match="inpainting"):
        load_policy(inpaint)


def test_eval_and_convert_end_to_end(tmp_path, policy):
    result = runner.invoke(
        app,
        [
            "eval",
            "pusht",
            "--ckpt",
            str(CKPT),
            "--episodes",
            "1",
            "--solver",
            "ddim",
            "--steps",
            "4",
            "--compare",
            "--workers",
            "1",
            "--json",
            str(tmp_path / "e.json"),
        ],
    )
    assert result.exit_code == 0, result.output
    out = tmp_path / "converted"
    assert runner.invoke(app, ["convert", str(CKPT), str(out)]).exit_code == 0
    again = load_policy(out)
    x, t, c = torch.randn(2, 16, 2), torch.tensor([3, 50]), torch.randn(2, 2, 20)
    with torch.no_grad():
        assert torch.equal(again.predict_noise(c, x, t), policy.predict_noise(c, x, t))


def test_a_ray_actor_loads_the_file_the_driver_put_as_bytes(policy):
    from falcon_cli.ray_backend import checkpoint_files, policy_from_files

    files = checkpoint_files(CKPT)
    assert list(files) == [CKPT.name]
    theirs = policy_from_files(files)
    ours, got = policy.net.state_dict(), theirs.net.state_dict()
    assert theirs.config == policy.config and all(torch.equal(got[k], ours[k]) for k in ours)
