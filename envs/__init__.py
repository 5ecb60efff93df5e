"""Benchmark environments re-created for Falcon (Gymnasium API), registered under ``falcon/``.

This package knows nothing of policies; heavy simulators (robosuite, metaworld) are imported lazily.
"""

from gymnasium.envs.registration import register, registry

if "falcon/PushT-v0" not in registry:
    register(id="falcon/PushT-v0", entry_point="envs.pusht:PushTEnv", max_episode_steps=300)
if "falcon/BlockPush-v0" not in registry:
    register(id="falcon/BlockPush-v0", entry_point="envs.blockpush:BlockPushEnv", max_episode_steps=350)
