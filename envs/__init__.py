"""Benchmark environments re-created for Falcon (Gymnasium API), registered under ``falcon/``.

This package knows nothing of policies; heavy simulators (robosuite, metaworld) are imported lazily.
"""

from gymnasium.envs.registration import register, registry

if "falcon/PushT-v0" not in registry:
    register(id="falcon/PushT-v0", entry_point="envs.pusht:PushTEnv", max_episode_steps=300)
if "falcon/BlockPush-v0" not in registry:
    register(id="falcon/BlockPush-v0", entry_point="envs.blockpush:BlockPushEnv", max_episode_steps=350)
_ROBOMIMIC = "envs.robomimic:RoboMimicEnv"  # robosuite is imported when an env is made, not here
if "falcon/Lift-v0" not in registry:
    register(id="falcon/Lift-v0", entry_point=_ROBOMIMIC, kwargs={"task": "lift"}, max_episode_steps=400)
if "falcon/Can-v0" not in registry:
    register(id="falcon/Can-v0", entry_point=_ROBOMIMIC, kwargs={"task": "can"}, max_episode_steps=400)
if "falcon/Square-v0" not in registry:
    register(id="falcon/Square-v0", entry_point=_ROBOMIMIC, kwargs={"task": "square"}, max_episode_steps=400)
if "falcon/Transport-v0" not in registry:
    register(id="falcon/Transport-v0", entry_point=_ROBOMIMIC, kwargs={"task": "transport"}, max_episode_steps=700)
if "falcon/ToolHang-v0" not in registry:
    register(id="falcon/ToolHang-v0", entry_point=_ROBOMIMIC, kwargs={"task": "tool_hang"}, max_episode_steps=700)
if "falcon/MetaWorld-v0" not in registry:  # metaworld is imported when an env is made, not here
    register(id="falcon/MetaWorld-v0", entry_point="envs.metaworld:MetaWorldEnv", max_episode_steps=500)
