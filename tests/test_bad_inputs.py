"""Bad input, careless use and interrupted runs: each ends in one clear error or is handled correctly, never in a
silently wrong result or a lost log. One test per class of probe."""

from __future__ import annotations

import json
import math
import os
import re
import signal

import gymnasium as gym
import numpy as np
import pytest
import torch
from cli_helpers import run_ok as _ok
from tiny_policy import TinyPolicy
from typer.testing import CliRunner

import envs  # noqa: F401  (registers the envs)
from checkpoints import bundled
from falcon_cli import runner
from falcon_cli.main import app
from falcon_cli.pool import worker_pool
from falcon_cli.runner import RunSpec, read_log, run_key
from wrappers import FalconActionChunkWrapper, FalconConfig, FalconInputError

FAST = ["--solver", "ddim", "--steps", "2", "--no-falcon", "--workers", "1"]


def _fails(args: list[str]) -> str:
    """Run ``falcon ARGS``; require a usage error (exit 2, no traceback) and return its output."""
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output + repr(result.exception)
    assert "Traceback" not in result.output
    return " ".join(result.output.replace("│", " ").split())  # the message as one line, out of Rich's error box


# ------------------------------------------------------------------ API: what users pass, what policies return
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"shift": "no"}, "shift must be True or False"),
        ({"buffer_size": 2.5}, "buffer_size must be an integer"),
        ({"k_min": "a"}, "k_min must be an integer"),
        ({"k_min": True}, "k_min must be an integer"),
        ({"epsilon": math.nan}, "epsilon must be a finite number"),
        ({"kappa": math.nan}, "kappa must be a finite number"),
        ({"delta": 1.5}, "delta must be in [0, 1]"),
        ({"epsilon": -0.1}, "epsilon must be >= 0"),
        ({"score_stride": 0}, "score_stride must be >= 1"),
        ({"dist": "cos"}, "dist must be 'rms' or 'l2'"),
    ],
)
def test_falcon_config_refuses_wrong_types_and_ranges(kwargs, words):
    with pytest.raises(ValueError, match=re.escape(f"FalconConfig.{words}")):
        FalconConfig(**kwargs)


def test_a_k_min_beyond_the_schedule_is_refused():
    with pytest.raises(FalconInputError, match="k_min 500 >= the schedule's 100 train steps"):
        FalconActionChunkWrapper(TinyPolicy(), "ddim", 4, falcon=FalconConfig(k_min=500))


class _BadActions(TinyPolicy):
    def __init__(self, mode: str) -> None:
        super().__init__()
        self.mode = mode

    def unnormalize_action(self, a: torch.Tensor) -> torch.Tensor:
        if self.mode == "nan":
            return a * math.nan
        if self.mode == "shape":
            return a[..., :1]  # one action dim of two: would broadcast into the queue
        return a.numpy()


@pytest.mark.parametrize(("mode", "words"), [("nan", "non-finite"), ("shape", "returned shape"), ("np", "Tensor")])
def test_what_a_policy_returns_is_checked(mode, words):
    agent = FalconActionChunkWrapper(_BadActions(mode), "ddim", 2, seed=0)
    with pytest.raises(FalconInputError, match=f"_BadActions.unnormalize_action.*{words}"):
        agent.act(np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize(
    ("schedule", "words"),
    [(torch.linspace(0.01, 0.99, 100), "must not increase"), (torch.linspace(1.5, 0.1, 100), r"in \(0, 1\]")],
)
def test_a_bad_schedule_is_refused_with_its_values(schedule, words):
    policy = TinyPolicy()
    policy.alphas_cumprod = schedule
    with pytest.raises(FalconInputError, match=words):
        FalconActionChunkWrapper(policy, "ddim", 4)


# ------------------------------------------------------------------ envs
def test_blockpush_clips_relative_actions_to_their_box():
    env = gym.make("falcon/BlockPush-v0")
    obs, _ = env.reset(seed=0)
    start = obs[8:10].copy()  # the effector target
    obs, *_ = env.step(np.array([0.5, -0.5]))  # five times the box
    assert np.all(np.abs(obs[8:10] - start) <= 0.1 + 1e-6) and np.abs(obs[8:10] - start).max() > 0.05


def test_pusht_refuses_a_nan_state():
    env = gym.make("falcon/PushT-v0")
    with pytest.raises(ValueError, match="5 finite numbers"):
        env.reset(seed=0, options={"reset_to_state": [100.0, 100.0, math.nan, 256.0, 0.0]})


# ------------------------------------------------------------------ runs: resume, logs, outputs
def test_the_resume_key_names_env_weights_and_protocol():
    spec = RunSpec("ddim", 8, None)
    key = run_key("pusht", bundled("pusht"), spec)
    assert key != run_key("blockpush", bundled("pusht"), spec)  # another env
    assert key != run_key("pusht", bundled("lift"), spec)  # other weights
    assert key != run_key("pusht", bundled("pusht"), RunSpec("ddim", 8, None, extra={"protocol": "paper"}))
    assert key == run_key("pusht", str(bundled("pusht")) + "/", spec)  # the same weights by another path


def test_a_corrupt_log_is_read_around_not_merged(tmp_path):
    log = tmp_path / "l.jsonl"
    good = {"run": "k", "episode": {"seed": 3, "score": 1.0}}
    lines = [b"\x00\xff\xfe binary", b"[1, 2]", b'{"run": "k"}', b'{"run": "k", "episode": {"seed": "x"}}']
    log.write_bytes(b"\n".join([*lines, json.dumps(good).encode(), json.dumps({**good, "run": "other"}).encode()]))
    assert read_log(log, "k", [3]) == ({3: good["episode"]}, 4)


def test_a_rerun_without_resume_moves_the_log_aside(tmp_path):
    out = tmp_path / "e.json"
    _ok(["eval", "pusht", "--episodes", "1", "--json", str(out), *FAST])
    log = tmp_path / "e.json.episodes.jsonl"
    first = log.read_text()
    result = _ok(["eval", "pusht", "--episodes", "1", "--json", str(out), *FAST])
    assert "moved the earlier episode log" in result.output
    assert (tmp_path / "e.json.episodes.jsonl.1.bak").read_text() == first and log.exists()


def test_a_resumed_log_of_another_env_is_not_reused(tmp_path):
    out = tmp_path / "e.json"
    _ok(["eval", "pusht", "--episodes", "1", "--json", str(out), *FAST])
    log = tmp_path / "e.json.episodes.jsonl"
    rec = json.loads(log.read_text())
    rec["run"] = rec["run"].replace('"env": "pusht"', '"env": "blockpush"')  # as if written by another env's eval
    rec["episode"]["score"] = -1.0
    log.write_text(json.dumps(rec) + "\n")
    _ok(["eval", "pusht", "--episodes", "1", "--json", str(out), "--resume", *FAST])
    assert json.loads(out.read_text())["runs"][0]["episodes"][0]["score"] >= 0.0  # ran again, not merged


def test_ctrl_c_ends_in_one_line_with_exit_130_and_resume_finishes_the_log(tmp_path, monkeypatch):
    out, real, seeds = tmp_path / "e.json", runner.run_episode, []

    def interrupted(job):  # Ctrl-C arrives during the second episode
        seeds.append(job[3])  # the job's seed
        if len(seeds) > 1:
            raise KeyboardInterrupt
        return real(job)

    monkeypatch.setattr(runner, "run_episode", interrupted)
    result = CliRunner().invoke(app, ["eval", "pusht", "--episodes", "2", "--json", str(out), *FAST])
    assert result.exit_code == 130, result.output + repr(result.exception)
    assert "Traceback" not in result.output and "Aborted" not in result.output
    assert "falcon eval: interrupted; " in result.output and "--resume" in result.output
    log = tmp_path / "e.json.episodes.jsonl"
    assert [json.loads(line)["episode"]["seed"] for line in log.read_text().splitlines()] == seeds[:1]
    monkeypatch.setattr(runner, "run_episode", real)
    _ok(["eval", "pusht", "--episodes", "2", "--json", str(out), "--resume", *FAST])
    assert [e["seed"] for e in json.loads(out.read_text())["runs"][0]["episodes"]] == seeds


def test_pool_workers_leave_ctrl_c_to_the_driver():
    """A terminal's Ctrl-C reaches every worker too; they ignore it (no traceback each) and the driver handles it."""
    with worker_pool(1) as pool:
        pid = pool.apply(os.getpid)
        os.kill(pid, signal.SIGINT)
        assert pool.apply(os.getpid) == pid and pool.apply(abs, (-3,)) == 3


def test_outputs_are_checked_before_the_run(tmp_path):
    (tmp_path / "dir.json").mkdir()
    assert "it is a folder" in _fails(["eval", "pusht", "--episodes", "1", "--json", str(tmp_path / "dir.json"), *FAST])


# ------------------------------------------------------------------ hostile checkpoint files (generated here)
def _torch_zip(path, data_pkl: bytes, like: object = None):
    """A torch zip archive whose data.pkl is ``data_pkl``, the rest of its layout (and records) from a real
    ``torch.save`` of ``like``."""
    import io
    import zipfile

    buf = io.BytesIO()
    torch.save({"cfg": {}, "state_dicts": {}} if like is None else like, buf)
    src = zipfile.ZipFile(io.BytesIO(buf.getvalue()))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name in src.namelist():
            z.writestr(name, data_pkl if name.endswith("data.pkl") else src.read(name))
    return path


def _saved(path, obj, **kwargs):
    torch.save(obj, path, **kwargs)
    return path


def _payloads(tmp):
    import io
    import zipfile

    shared = []
    for _ in range(60):
        shared = [shared, shared]  # 2^60 paths through 60 objects
    legacy = io.BytesIO()
    torch.save({"cfg": {}, "state_dicts": {}}, legacy, _use_new_zipfile_serialization=False)
    tail = io.BytesIO()
    zipfile.ZipFile(tail, "w").writestr("x", "y")
    (tmp / "legacy.ckpt").write_bytes(legacy.getvalue() + tail.getvalue())  # passes zipfile.is_zipfile
    with zipfile.ZipFile(tmp / "bomb.ckpt", "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("archive/data.pkl", b"\0" * (8 << 20))
    huge_storage = b"\x80\x02ctorch\nFloatStorage\n\x8a\x05\x00\xe8vH\x17\x85R."  # FloatStorage(10**11)
    small, like = io.BytesIO(), {"cfg": {}, "state_dicts": {"m": {"x": torch.zeros(4)}}}
    torch.save(like, small)
    pkl = zipfile.ZipFile(io.BytesIO(small.getvalue())).read("archive/data.pkl")
    at = pkl.find(b"K\x04", pkl.find(b"cpu"))  # the storage's element count, 4
    claims_more = pkl[:at] + b"J" + (10**8).to_bytes(4, "little") + pkl[at + 2 :]  # ... now 10^8
    dill_type = b"cdill._dill\n_load_type\nX\x04\x00\x00\x00type\x85R"
    return {
        "legacy torch format with a zip appended": (tmp / "legacy.ckpt", "no zip signature"),
        "zip bomb": (tmp / "bomb.ckpt", "is compressed"),
        "class-building dill type": (
            _torch_zip(tmp / "t.ckpt", b"\x80\x02}(X\x03\x00\x00\x00cfg" + dill_type + b"u."),
            "refused dill type 'type'",
        ),
        "a function global": (_torch_zip(tmp / "g.ckpt", b"\x80\x02cos\nsystem\nX\x02\x00\x00\x00id\x85R."), "system"),
        "storage allocation": (
            _saved(tmp / "s.ckpt", {"cfg": {}, "state_dicts": {}, "pickles": {"x": huge_storage}}),
            "FloatStorage",
        ),
        "stride-0 tensor": (
            _saved(tmp / "z.ckpt", {"cfg": {}, "state_dicts": {"m": {"x": torch.zeros(1).expand(10**9)}}}),
            "refused tensor view",
        ),
        "self-sharing config": (_saved(tmp / "n.ckpt", {"cfg": shared, "state_dicts": {}}), "more than 1000000"),
        "EXT opcode": (_torch_zip(tmp / "e.ckpt", b"\x80\x02\x82\x01."), "extension code"),
        "storage larger than its record": (
            _torch_zip(tmp / "c.ckpt", claims_more, like),
            "does not match expected size",
        ),
        "not a workspace": (_saved(tmp / "w.ckpt", [1, 2, 3]), "no cfg / state_dicts"),
    }


def test_every_hostile_checkpoint_is_refused_in_one_line(tmp_path):
    from checkpoints import CheckpointError
    from checkpoints.dp_loader import read_dp_checkpoint

    for name, (path, words) in _payloads(tmp_path).items():
        with pytest.raises(CheckpointError, match=re.escape(words)) as err:
            read_dp_checkpoint(path)
        assert "\n" not in str(err.value), name
    assert not list(tmp_path.glob("*.patch")) and not list(tmp_path.parent.glob("*.patch"))


def test_the_cli_refuses_a_hostile_checkpoint_with_exit_code_2(tmp_path):
    path, words = _payloads(tmp_path)["legacy torch format with a zip appended"]
    assert words in _fails(["eval", "pusht", "--ckpt", str(path), "--episodes", "1", *FAST]).replace("\n", " ")


@pytest.mark.parametrize("command", ["eval", "tune"])
def test_a_missing_checkpoint_is_refused_before_ray_is_started(tmp_path, monkeypatch, command):
    """A mistyped --ckpt stops while the options are parsed: with --backend ray no actor is made (which would start
    or join Ray first, seconds before the same one-line error)."""
    from falcon_cli import ray_backend

    made = []
    monkeypatch.setattr(ray_backend, "prepare", lambda *args: made.append(args))
    missing = tmp_path / "no_such_ckpt"
    out = _fails([command, "lift", "--ckpt", str(missing), "--backend", "ray", "--workers", "1"])
    assert "checkpoint not found" in out and str(missing) in out.replace(" ", ""), out  # Rich may fold the path
    assert made == []


# ------------------------------------------------------------------ our checkpoint format: config vs weights
def _edited(tmp, edit):
    """A copy of the bundled PushT checkpoint with ``edit(config)`` applied."""
    import shutil

    dst = tmp / "ckpt"
    shutil.copytree(bundled("pusht"), dst)
    config = json.loads((dst / "config.json").read_text())
    edit(config)
    (dst / "config.json").write_text(json.dumps(config))
    return dst


def _set(path: str, value):
    def edit(config):
        *parents, last = path.split(".")
        node = config
        for p in parents:
            node = node[p]
        if value is KeyError:
            del node[last]
        else:
            node[last] = value

    return edit


@pytest.mark.parametrize(
    ("path", "value", "words"),
    [
        ("normalizer.obs.scale", [1.0], "normalizer.obs.scale must be a list of 20 numbers, got 1 values"),
        ("normalizer.action.scale", [0.0, 1.0], "must hold finite nonzero numbers"),
        ("scheduler.num_train_timesteps", 1000, "is 1000, but the net was trained with 100"),
        ("scheduler.clip_sample", "false", "scheduler.clip_sample must be true or false"),
        ("scheduler.beta_schedule", "cosine", "scheduler.beta_schedule must be one of"),
        ("obs_dim", KeyError, "obs_dim is missing"),
        ("horizon", "16", "horizon must be an integer"),
        ("action_steps", 40, "action_steps must be in [1, 16]"),
        ("model.down_dims", [32, 64, 128], "has shape"),
        ("model.down_dims", [4096] * 8, "parameters (limit"),
        ("model.type", "MLP", "model.type must be one of"),
    ],
)
def test_a_config_is_checked_before_and_against_the_weights(tmp_path, path, value, words):
    from checkpoints import CheckpointError, load_policy

    with pytest.raises(CheckpointError, match=re.escape(words)) as err:
        load_policy(_edited(tmp_path, _set(path, value)))
    assert "\n" not in str(err.value)


def test_the_cli_refuses_a_bad_config_with_exit_code_2(tmp_path):
    ckpt = _edited(tmp_path, _set("scheduler.clip_sample", "false"))
    assert "must be true or false" in _fails(["eval", "pusht", "--ckpt", str(ckpt), "--episodes", "1", *FAST])


@pytest.mark.parametrize("seed", [-1, 2**63, True, "3", 1.5])
def test_seeds_outside_the_generators_range_are_refused(seed):
    with pytest.raises(FalconInputError, match="seed"):
        agent = FalconActionChunkWrapper(TinyPolicy(), "ddim", 2, seed=seed)
        agent.act(np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize(("option", "words"), [("--epsilon=nan", "must be a finite"), ("--k-min=500", ">= the")])
def test_cli_values_that_would_silently_disable_falcon_are_refused(option, words):
    args = ["eval", "pusht", "--solver", "ddim", "--steps", "2", "--episodes", "1", "--workers", "1", option]
    assert words in _fails(args)


def test_convert_refuses_a_missing_or_hostile_checkpoint(tmp_path):
    result = CliRunner().invoke(app, ["convert", str(tmp_path / "missing.ckpt"), str(tmp_path / "out")])
    assert result.exit_code == 2 and "not found" in result.output and "Traceback" not in result.output
    path, words = _payloads(tmp_path)["zip bomb"]
    result = CliRunner().invoke(app, ["convert", str(path), str(tmp_path / "out")])
    assert result.exit_code == 2 and words in result.output.replace("\n", " ") and not (tmp_path / "out").exists()


GADGETS = [
    ("builtins", "eval"),
    ("builtins", "exec"),
    ("builtins", "getattr"),
    ("builtins", "__import__"),
    ("os", "system"),
    ("subprocess", "Popen"),
    ("torch", "load"),
    ("torch.serialization", "load"),
    ("numpy", "load"),
    ("numpy.core.multiarray", "_reconstruct"),
    ("copyreg", "_reconstructor"),
    ("functools", "partial"),
    ("dill._dill", "_create_function"),
    ("dill._dill", "_create_type"),
    ("dill._dill", "_eval_repr"),
    ("pydoc", "locate"),
    ("collections", "namedtuple"),
]


@pytest.mark.parametrize(("module", "name"), GADGETS)
@pytest.mark.parametrize("opcode", ["GLOBAL", "INST"])
def test_every_gadget_global_is_refused(tmp_path, module, name, opcode):
    """Payloads that import a named callable (protocol 2 GLOBAL + REDUCE, or protocol 0 INST) never resolve it."""
    from checkpoints import CheckpointError
    from checkpoints.dp_loader import read_dp_checkpoint

    if opcode == "GLOBAL":
        body = b"\x80\x02" + f"c{module}\n{name}\n".encode() + b"X\x02\x00\x00\x00id\x85R."
    else:  # protocol 0: INST builds module.name('id')
        body = b"(S'id'\ni" + f"{module}\n{name}\n.".encode()
    with pytest.raises(CheckpointError, match="refused"):
        read_dp_checkpoint(_torch_zip(tmp_path / "g.ckpt", body))
    # the same inside the config's inner `pickles`, read by our unpickler directly
    with pytest.raises(CheckpointError, match="refused"):
        read_dp_checkpoint(_saved(tmp_path / "p.ckpt", {"cfg": {}, "state_dicts": {}, "pickles": {"x": body}}))


# ------------------------------------------------------------------ Gymnasium vector envs: both autoreset modes
@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_each_autoreset_mode_starts_the_new_episode_at_its_first_observation(mode):
    from gymnasium.vector import AutoresetMode

    policy = TinyPolicy(action_dim=1)
    vec = gym.make_vec("Pendulum-v1", num_envs=2, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode})
    agent = FalconActionChunkWrapper(policy, "ddim", 4, seed=0, autoreset_mode=vec.metadata["autoreset_mode"])
    assert vec.metadata["autoreset_mode"] == AutoresetMode(mode)
    obs, _ = vec.reset(seed=0)
    fresh, checked = None, 0
    for _ in range(215):
        action = agent.act(obs)
        if fresh is not None:  # the first action of the new episode, as a fresh agent given its first observation
            first_obs, single = fresh
            assert np.allclose(action[0], single.act(first_obs)), mode
            fresh, checked = None, checked + 1
        obs, _, terminated, truncated, _ = vec.step(action)
        if terminated[0] or truncated[0]:
            agent.reset(seed=[7], env_ids=[0])
            single = FalconActionChunkWrapper(policy, "ddim", 4, seed=7)
            if mode == "NextStep":  # the vector env ignores the next action and resets env 0 in that step
                assert np.all(agent.act(obs)[0] == 0)
                obs, *_ = vec.step(np.zeros((2, 1), dtype=np.float32))
            fresh = (obs[0], single)
    assert checked == 1


def test_a_vector_reset_without_the_autoreset_mode_is_refused():
    agent = FalconActionChunkWrapper(TinyPolicy(), "ddim", 2, seed=0)
    agent.act(np.zeros((2, 3), dtype=np.float32))
    with pytest.raises(FalconInputError, match="autoreset_mode=envs.metadata"):
        agent.reset(env_ids=[1])


def test_no_bundled_checkpoint_is_one_line_that_names_one_in_training(tmp_path, monkeypatch):
    import checkpoints

    monkeypatch.setattr(checkpoints, "bundled", lambda env: tmp_path / env)
    result = CliRunner().invoke(app, ["eval", "tool_hang", "--episodes", "1"])
    assert result.exit_code == 2 and "no checkpoint is bundled for tool_hang" in result.output, result.output
    assert "in training" not in result.output and "Traceback" not in result.output
    staged = tmp_path / "tool_hang" / "in_training"
    staged.mkdir(parents=True)
    result = CliRunner().invoke(app, ["eval", "tool_hang", "--episodes", "1"])
    assert result.exit_code == 2 and f"--ckpt{staged}" in "".join(result.output.split()), result.output
