"""PushT on pymunk 6 and 7: a recording made with gym-pusht on pymunk 6 (Diffusion Policy's physics) replayed
through ``envs.pusht``.

On pymunk 6 the replay is exact, step for step; on pymunk 7 it is exact until the first contact, and some episodes
part after one (the contact solver changed; docs/envs.md 1.11). The pymunk 6 replay runs in the small second environment
``.venv-pymunk6`` that ``scripts/setup.sh`` makes (pymunk 6, numpy, gymnasium, shapely: no torch), in a subprocess.
The fixture is made by ``scripts/record_pusht_pymunk6.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "pusht_pymunk6_replay.json"
PYMUNK6 = ROOT / ".venv-pymunk6" / "bin" / "python"


def replay_errors(path: Path = FIXTURE) -> list[list[float]]:
    """Per episode, per step: the largest difference (px or rad) between our pose and the recorded one."""
    from envs.pusht import PushTSim

    errors = []
    for ep in json.loads(path.read_text())["episodes"]:
        sim = PushTSim()
        sim.set_state(np.array(ep["start"]), legacy=True)
        per_step = []
        for action, agent, block in zip(ep["actions"], ep["agent"], ep["block"], strict=True):
            sim.step(np.array(action))
            per_step.append(float(max(np.abs(sim.agent_xy - agent).max(), np.abs(sim.block_pose - block).max())))
        errors.append(per_step)
    return errors


def first_contacts(path: Path = FIXTURE) -> list[int]:
    return [next(i for i, c in enumerate(ep["contacts"]) if c) for ep in json.loads(path.read_text())["episodes"]]


def test_the_fixture_was_made_on_pymunk_6_with_contacts_in_every_episode():
    made = json.loads(FIXTURE.read_text())["made_with"]
    assert made["pymunk"].startswith("6.") and made["gym-pusht"]
    assert all(c < 30 for c in first_contacts())  # every episode pushes the block early on


def test_on_pymunk_7_the_replay_parts_only_after_a_contact():
    """Same PD control and kinematics: exact until the first contact. pymunk 7's contact solver then parts some
    episodes (here 4 of 16; the gap grows chaotically to well over a pixel), not most."""
    import pymunk

    assert pymunk.version.startswith("7."), pymunk.version  # the main environment's pymunk
    errors = np.array(replay_errors())
    for err, contact in zip(errors, first_contacts(), strict=True):
        assert err[: contact + 1].max() < 1e-9
    parted = errors.max(axis=1) > 1e-9
    assert 1 <= parted.sum() <= len(errors) // 2 and errors.max() > 1.0


def test_on_pymunk_6_the_replay_is_exact_step_for_step():
    assert PYMUNK6.exists(), f"{PYMUNK6} is missing: make it with `bash scripts/setup.sh`"
    code = (
        "import importlib.util, json, sys, pymunk;"
        f"sys.path.insert(0, {str(ROOT)!r});"
        f"spec = importlib.util.spec_from_file_location('replay', {__file__!r});"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m);"
        "print(json.dumps({'pymunk': pymunk.version, 'errors': m.replay_errors()}))"
    )
    out = subprocess.run([str(PYMUNK6), "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["pymunk"].startswith("6."), result["pymunk"]
    assert max(max(e) for e in result["errors"]) < 1e-9  # every step of every episode, contacts included


if __name__ == "__main__":  # the pymunk 6 environment's own run: python tests/test_pymunk6.py
    worst = max(max(e) for e in replay_errors())
    print(f"largest difference over the replay: {worst:.3g}")
    sys.exit(0 if worst < 1e-9 else 1)
