"""A worker reuses its env from one episode to the next (building a robosuite env costs seconds): the episode a
reused env gives must be the one a fresh env gives, for every kind of env."""

from __future__ import annotations

import pytest

from checkpoints import bundled
from falcon_cli import runner
from falcon_cli.runner import RunSpec, run_episode

FALCON = {"epsilon": 0.05, "delta": 0.1, "k_min": 10, "buffer_size": 50, "kappa": 1.0, "shift": True}
TIMING = ("latency_ms", "falcon_ms", "score_net_ms")


def _episode(env: str, seed: int) -> dict:
    spec = RunSpec("ddim", 4, FALCON, extra={"max_steps": 32})
    ep = run_episode((env, str(bundled(env)), spec.__dict__, seed, 1, None))
    ep["decisions"] = [{k: v for k, v in d.items() if k not in TIMING} for d in ep["decisions"]]
    return {k: v for k, v in ep.items() if k not in ("wall_s", "max_rss_mb")}


@pytest.mark.parametrize("env", ["pusht", "blockpush", "lift", "metaworld/drawer-open-v3"])
def test_a_reused_env_gives_the_episode_a_fresh_one_gives(env):
    runner._ENV.clear()
    _episode(env, 100003)  # an earlier episode in this process leaves its env behind
    made = next(iter(runner._ENV.values()))
    reused = _episode(env, 100004)
    assert next(iter(runner._ENV.values())) is made  # the same env object ran the second episode
    runner._ENV.clear()
    fresh = _episode(env, 100004)
    assert reused == fresh  # decisions (their NFE, start, distances to the reference), actions, score, path
    assert any(d["min_distance"] is not None for d in fresh["decisions"])  # Falcon scored: observations compared


def test_other_settings_close_the_env_and_build_a_new_one():
    runner._ENV.clear()
    _episode("pusht", 100000)
    first = next(iter(runner._ENV.values()))
    spec = RunSpec("ddim", 2, None, extra={"max_steps": 8, "protocol": "paper"})
    run_episode(("pusht", str(bundled("pusht")), spec.__dict__, 100000, 1, None))
    assert len(runner._ENV) == 1 and next(iter(runner._ENV.values())) is not first
    runner._ENV.clear()
