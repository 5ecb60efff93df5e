"""Record the PushT replay fixture from gym-pusht on pymunk 6: start states, actions and every step's poses.

Diffusion Policy's PushT demos and checkpoints were made on pymunk 6, whose contact solver differs from pymunk 7's.
``tests/test_pymunk6.py`` replays this recording through ``envs.pusht`` on pymunk 6 (exact) and on pymunk 7 (equal up
to the first contact). The recording comes from gym-pusht, an independent implementation of the same env, so the test
checks our env against someone else's, not against itself. It runs outside the project's environment (gym-pusht pulls
pygame, OpenCV and scikit-image), once; the fixture is committed:

    python3.11 -m venv /tmp/gp && /tmp/gp/bin/pip install "gym-pusht==0.1.5" "pymunk==6.11.1" "numpy<2"
    /tmp/gp/bin/python scripts/record_pusht_pymunk6.py tests/fixtures/pusht_pymunk6_replay.json

The actions are drawn before the episode from a seeded RNG (a random walk of targets around the block), so the file is
a pure replay: no policy, no feedback.
"""

from __future__ import annotations

import json
import sys
from importlib.metadata import version

import numpy as np

EPISODES, STEPS, SEED = 16, 100, 0


def episode_plan(rng: np.random.Generator) -> tuple[list[float], np.ndarray]:
    """A start state drawn as DP's reset draws it (uniform ranges) and a smooth random walk of targets around the
    block, the kind of pushing a teleoperated demo does (slides, turns, pushes against the walls)."""
    start = [*rng.uniform(50, 450, 2), *rng.uniform(100, 400, 2), rng.uniform(-np.pi, np.pi)]
    block = np.array(start[2:4])
    target, actions = block.copy(), []
    for _ in range(STEPS):
        target = np.clip(target + rng.normal(0, 25, 2) + 0.1 * (block - target), 20, 492)
        actions.append(target.copy())
    return [float(v) for v in start], np.array(actions)


def main(out: str) -> None:
    import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
    import gymnasium as gym

    episodes, rng = [], np.random.default_rng(SEED)
    for _ in range(EPISODES):
        start, actions = episode_plan(rng)
        env = gym.make("gym_pusht/PushT-v0", obs_type="state", render_mode="rgb_array").unwrapped
        env.reset(options={"reset_to_state": start})
        rec = {"start": start, "actions": [], "agent": [], "block": [], "contacts": []}
        for action in actions:
            env.step(action)
            rec["actions"].append(action.tolist())
            rec["agent"].append(list(env.agent.position))
            rec["block"].append([*env.block.position, env.block.angle])
            rec["contacts"].append(env.n_contact_points)
        episodes.append(rec)
        env.close()
    made_with = {k: version(k) for k in ("gym-pusht", "pymunk", "numpy")}
    note = "gym-pusht on pymunk 6: poses after each 10 Hz step; made by scripts/record_pusht_pymunk6.py"
    with open(out, "w") as fh:
        json.dump({"note": note, "made_with": made_with, "episodes": episodes}, fh)
        fh.write("\n")
    first = [next((i for i, c in enumerate(e["contacts"]) if c), None) for e in episodes]
    print(f"wrote {out}: {len(episodes)} episodes x {STEPS} steps, first contacts at steps {first}; {made_with}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/pusht_pymunk6_replay.json")
