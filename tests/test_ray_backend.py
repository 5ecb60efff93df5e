"""``--backend ray``: the same episodes as the process pool, on a local Ray instance with 2 CPUs; a killed worker
loses and duplicates nothing; an episode that raises names its seed; a resumed log runs only what is missing."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest
import torch
from typer.testing import CliRunner

from checkpoints import bundled, load_policy
from falcon_cli import ray_backend, runner
from falcon_cli.main import app
from falcon_cli.runner import RunSpec, run_arm

ray = pytest.importorskip("ray")  # the ray extra is in `all`, so CI has it
TIMING = ("wall_s", "max_rss_mb")
DECISION_TIMING = ("latency_ms", "falcon_ms", "score_net_ms")
CKPT = str(bundled("pusht"))


def _plain(eps: list[dict]) -> list[dict]:
    """Episode records without the timings, which differ from run to run."""
    out = []
    for e in eps:
        d = {k: v for k, v in e.items() if k not in TIMING}
        d["decisions"] = [{k: v for k, v in x.items() if k not in DECISION_TIMING} for x in e["decisions"]]
        out.append(d)
    return out


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray_backend._STATE.update(actors=None, key=None, policies={})
    ray.shutdown()


@pytest.fixture
def on_ray():
    runner.use_backend("ray")
    yield
    runner.use_backend("local")


def _run(spec: RunSpec, seeds: list[int], log=None, resume=False) -> list[dict]:
    return run_arm("pusht", CKPT, spec, seeds, 2, log, resume, None, None, 1)


SPEC = RunSpec("ddim", 4, {"epsilon": 0.05, "k_min": 10}, "ddim-4 Falcon", {"max_steps": 40})
SEEDS = [100000, 100001, 100002, 100003]


def test_ray_gives_the_episodes_the_process_pool_gives(on_ray, tmp_path):
    on = _run(SPEC, SEEDS, tmp_path / "ray.jsonl")
    runner.use_backend("local")
    here = _run(SPEC, SEEDS)
    assert [e["seed"] for e in on] == SEEDS and _plain(on) == _plain(here)
    assert len((tmp_path / "ray.jsonl").read_text().splitlines()) == 4  # the driver wrote the log


def test_a_killed_worker_loses_and_duplicates_nothing(on_ray, tmp_path):
    spec = RunSpec("ddim", 16, None, "ddim-16", {"max_steps": 80})
    seeds = list(range(100000, 100006))
    log = tmp_path / "kill.jsonl"
    result: dict = {}
    worker = threading.Thread(target=lambda: result.update(eps=_run(spec, seeds, log)))
    worker.start()
    deadline = time.time() + 120
    while not (log.exists() and log.read_text().strip()) and time.time() < deadline:
        time.sleep(0.2)  # the first episode has finished: the actors are busy with the next ones
    pid = ray_backend.actor_pids()[0]
    os.kill(pid, signal.SIGKILL)
    worker.join(timeout=300)
    assert not worker.is_alive()
    assert pid not in ray_backend.actor_pids()  # the actor was restarted in a new process
    eps = result["eps"]
    assert [e["seed"] for e in eps] == seeds
    logged = [json.loads(line)["episode"]["seed"] for line in log.read_text().splitlines()]
    assert sorted(logged) == seeds  # each seed once: the killed episode was retried, not lost or doubled
    runner.use_backend("local")
    assert _plain(eps) == _plain(_run(spec, seeds))


def test_an_episode_that_raises_names_its_seed(on_ray):
    bad = RunSpec("ddim", 2, None, "bad", {"max_steps": 4, "env_kwargs": {"no_such_option": 1}})
    with pytest.raises(ray_backend.EpisodeError, match=r"seed 100000: TypeError: .*no_such_option"):
        _run(bad, [100000])


def test_a_resumed_log_runs_only_the_missing_seeds(on_ray, tmp_path):
    log = tmp_path / "resume.jsonl"
    runner.use_backend("local")
    _run(SPEC, SEEDS[:2], log)
    runner.use_backend("ray")
    calls_before = len(log.read_text().splitlines())
    eps = _run(SPEC, SEEDS, log, resume=True)
    assert calls_before == 2 and len(log.read_text().splitlines()) == 4 and [e["seed"] for e in eps] == SEEDS


def test_backend_options_are_checked():
    for args, words in (
        (["--backend", "spark"], "--backend must be one of local, ray, got 'spark'"),
        (["--address", "auto"], "--address is for --backend ray"),
    ):
        result = CliRunner().invoke(app, ["eval", "pusht", "--episodes", "1", *args])
        assert result.exit_code == 2 and "Traceback" not in result.output
        assert words in " ".join(result.output.replace("│", " ").split())


def test_an_address_with_no_instance_or_no_token_is_a_one_line_error(monkeypatch):
    def refuse(**_):  # what ray.init raises for a token-authenticated cluster when this host has no token
        raise ray.exceptions.AuthenticationError("Token authentication is enabled on this client,\nbut it has no token")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", refuse)
    result = CliRunner().invoke(app, ["eval", "pusht", "--episodes", "1", "--backend", "ray", "--address", "auto"])
    assert result.exit_code == 2 and "Traceback" not in result.output
    words = " ".join(result.output.replace("│", " ").split())
    assert "--address auto: Token authentication is enabled on this client, but it has no token" in words


@pytest.mark.parametrize("where", [CKPT, f"{CKPT}/config.json"])
def test_the_actors_load_the_checkpoint_the_driver_put_as_bytes(where):
    files = ray_backend.checkpoint_files(where)
    assert sorted(files) == ["config.json", "model.safetensors"]
    mine, theirs = load_policy(CKPT), ray_backend.policy_from_files(files)
    assert theirs.config == mine.config
    ours, got = mine.net.state_dict(), theirs.net.state_dict()
    assert list(got) == list(ours) and all(torch.equal(got[k], ours[k]) for k in ours)


def test_the_actors_are_made_when_the_command_starts_and_then_reused(tmp_path):
    for actor in ray_backend._STATE["actors"] or []:  # none left from the tests before
        ray.kill(actor)
    ray_backend._STATE.update(actors=None, key=None)
    runner.use_backend("ray", None, 2, 1)  # what a command does first: the actors exist before any episode runs
    try:
        made = ray_backend.actor_pids()
        assert len(made) == 2
        _run(SPEC, SEEDS[:2], tmp_path / "early.jsonl")
        assert ray_backend.actor_pids() == made  # the episodes ran on those actors, not on new ones
    finally:
        runner.use_backend("local")
