"""Read original Diffusion Policy workspace checkpoints (``.ckpt``) without running code hidden in the pickle.

Such a file is ``torch.save({"cfg": DictConfig, "state_dicts": {...}, "pickles": {...}})`` written with dill.
We unpickle it with a restricted unpickler that resolves only the handful of globals these files need (tensor
rebuild, OpenConf containers as inert stand-ins, a few builtins and collections) and refuses anything else
before it can run. No hydra, omegaconf or diffusion_policy package is imported.
"""

from __future__ import annotations

import _codecs
import builtins
import collections
import io
import pickle
import typing
import zipfile
from pathlib import Path
from typing import Any

import torch

from .policy import CheckpointError, DiffusionPolicy, build_net

_OMEGACONF = {
    ("omegaconf.dictconfig", "DictConfig"),
    ("omegaconf.listconfig", "ListConfig"),
    ("omegaconf.base", "ContainerMetadata"),
    ("omegaconf.base", "Metadata"),
    ("omegaconf.nodes", "AnyNode"),
    ("omegaconf.nodes", "StringNode"),
    ("omegaconf.nodes", "IntegerNode"),
    ("omegaconf.nodes", "FloatNode"),
    ("omegaconf.nodes", "BooleanNode"),
    ("omegaconf.nodes", "BytesNode"),
    ("omegaconf.nodes", "PathNode"),
}
_SAFE = {
    ("collections", "OrderedDict"): collections.OrderedDict,
    ("collections", "defaultdict"): collections.defaultdict,
    ("_codecs", "encode"): _codecs.encode,
    ("typing", "Any"): typing.Any,
    ("torch._utils", "_rebuild_tensor_v2"): torch._utils._rebuild_tensor_v2,
    ("torch", "FloatStorage"): torch.FloatStorage,
}
_BUILTIN_TYPES = {"str", "int", "float", "bool", "list", "dict", "tuple", "bytes", "NoneType", "set", "object", "type"}


class _Inert:
    """Stand-in for an OmegaConf class: keeps the pickled state, runs nothing."""

    kind = "node"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args

    def __setstate__(self, state: Any) -> None:
        self.state = state


def _inert(name: str) -> type:
    kind = "dict" if name == "DictConfig" else "list" if name == "ListConfig" else "node"
    return type(name, (_Inert,), {"kind": kind})


def _load_type(name: str) -> type:
    """dill's ``_load_type`` for builtin types only."""
    if name not in _BUILTIN_TYPES:
        raise pickle.UnpicklingError(f"refused dill type {name!r} in checkpoint")
    return type(None) if name == "NoneType" else getattr(builtins, name)


class RestrictedUnpickler(pickle.Unpickler):
    """Resolves only the globals Diffusion Policy checkpoints use; anything else raises before it runs."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _SAFE:
            return _SAFE[(module, name)]
        if (module, name) in _OMEGACONF:
            return _inert(name)
        if (module, name) == ("dill._dill", "_load_type"):
            return _load_type
        raise pickle.UnpicklingError(
            f"refused to load {module}.{name}: not something a Diffusion Policy checkpoint needs (possibly malicious)"
        )


class _RestrictedPickle:
    """A ``pickle_module`` for ``torch.load`` that unpickles with RestrictedUnpickler."""

    Unpickler = RestrictedUnpickler
    __name__ = "restricted_pickle"

    @staticmethod
    def load(f: Any, **kwargs: Any) -> Any:
        return RestrictedUnpickler(f, **kwargs).load()


def to_plain(node: Any) -> Any:
    """OmegaConf stand-ins -> plain dicts, lists and values."""
    if isinstance(node, _Inert):
        state = getattr(node, "state", {}) or {}
        content = state.get("_content", state.get("_val"))
        if node.kind == "dict":
            return {k: to_plain(v) for k, v in (content or {}).items()}
        if node.kind == "list":
            return [to_plain(v) for v in (content or [])]
        return to_plain(state.get("_val"))
    if isinstance(node, dict):
        return {k: to_plain(v) for k, v in node.items()}
    if isinstance(node, list | tuple):
        return [to_plain(v) for v in node]
    return node


def read_dp_checkpoint(path: str | Path) -> dict:
    """The checkpoint's payload with ``cfg`` as plain dicts and the ``pickles`` decoded (restricted too)."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path} is not a torch zip checkpoint (corrupt, truncated or another format)")
    try:
        payload = torch.load(path, map_location="cpu", pickle_module=_RestrictedPickle, weights_only=False)
    except pickle.UnpicklingError as e:
        raise CheckpointError(f"{path}: {e}") from e
    except (RuntimeError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise CheckpointError(f"{path} is corrupt or truncated: {e}") from e
    if not isinstance(payload, dict) or "cfg" not in payload or "state_dicts" not in payload:
        raise CheckpointError(f"{path} is not a Diffusion Policy workspace checkpoint (no cfg / state_dicts)")
    pickles = {}
    for k, v in (payload.get("pickles") or {}).items():
        if not isinstance(v, bytes):
            raise CheckpointError(f"{path}: pickles[{k!r}] should hold pickled bytes, got {type(v).__name__}")
        try:
            pickles[k] = RestrictedUnpickler(io.BytesIO(v)).load()
        except (pickle.UnpicklingError, EOFError) as e:
            raise CheckpointError(f"{path}: pickles[{k!r}]: {e}") from e
    return {"cfg": to_plain(payload["cfg"]), "state_dicts": payload["state_dicts"], "pickles": pickles}


def dp_task_env(task: str | None) -> tuple[str | None, str]:
    """Our env name and observation type for a Diffusion Policy task name (each env's spec lists its DP tasks);
    ``(None, "state")`` for a task we have no env for.

    >>> dp_task_env("blockpush_lowdim_seed_abs"), dp_task_env("pusht_lowdim")
    (('blockpush', 'state'), ('pusht', 'keypoints'))
    """
    from envs import task_specs

    for spec in task_specs().values():
        if task in spec.dp_tasks:
            return spec.name, spec.obs_type
    return None, "state"


def dp_config(cfg: dict) -> dict:
    """Our policy config from a Diffusion Policy cfg; refuses what the protocol cannot express exactly."""
    pol = cfg["policy"]
    target = pol.get("_target_", "")
    if "DiffusionUnetLowdimPolicy" not in target:
        raise CheckpointError(f"unsupported policy {target!r}: only DiffusionUnetLowdimPolicy checkpoints load")
    if not cfg.get("obs_as_global_cond", pol.get("obs_as_global_cond", False)):
        raise CheckpointError(
            "this checkpoint conditions by inpainting (obs_as_global_cond: false); only "
            "global-condition checkpoints are supported"
        )
    if pol.get("obs_as_local_cond") or pol.get("pred_action_steps_only"):
        raise CheckpointError("obs_as_local_cond / pred_action_steps_only checkpoints are not supported")
    sched = pol["noise_scheduler"]
    if sched.get("prediction_type", "epsilon") != "epsilon":
        raise CheckpointError(f"prediction_type {sched.get('prediction_type')!r} is not supported (epsilon only)")
    if sched.get("variance_type", "fixed_small") != "fixed_small":
        raise CheckpointError(f"variance_type {sched.get('variance_type')!r} is not supported (fixed_small only)")
    model = pol["model"]
    task = cfg.get("task_name") or cfg.get("task", {}).get("name")
    env, obs_type = dp_task_env(task)
    n_obs = int(pol["n_obs_steps"])
    return {
        "env": env,
        "task": task,
        "obs_type": obs_type,
        "obs_dim": int(pol["obs_dim"]),
        "action_dim": int(pol["action_dim"]),
        "abs_action": bool(str(task).endswith("_abs") or cfg.get("task", {}).get("abs_action", False)),
        "obs_steps": n_obs,
        "horizon": int(pol["horizon"]),
        "action_steps": int(pol["n_action_steps"]),
        "action_start": n_obs - 1 if pol.get("oa_step_convention", False) else n_obs,
        "model": {
            "type": "ConditionalUnet1D",
            "down_dims": list(model["down_dims"]),
            "kernel_size": int(model["kernel_size"]),
            "n_groups": int(model["n_groups"]),
            "diffusion_step_embed_dim": int(model["diffusion_step_embed_dim"]),
            "cond_predict_scale": bool(model["cond_predict_scale"]),
            "obs_as_global_cond": True,
        },
        "scheduler": {
            "type": sched.get("_target_", "").rsplit(".", 1)[-1],
            "num_train_timesteps": int(sched["num_train_timesteps"]),
            "beta_schedule": sched["beta_schedule"],
            "beta_start": float(sched.get("beta_start", 1e-4)),
            "beta_end": float(sched.get("beta_end", 0.02)),
            "clip_sample": bool(sched.get("clip_sample", True)),
            "prediction_type": "epsilon",
            **{k: sched[k] for k in ("set_alpha_to_one", "steps_offset", "timestep_spacing") if k in sched},
        },
        "num_inference_steps": int(pol.get("num_inference_steps", sched["num_train_timesteps"])),
        "data": {"source": "diffusion_policy checkpoint", "use_ema": bool(cfg.get("training", {}).get("use_ema"))},
    }


def load_dp_policy(path: str | Path) -> DiffusionPolicy:
    """A Diffusion Policy low-dim checkpoint as a protocol policy (EMA weights when ``training.use_ema``)."""
    raw = read_dp_checkpoint(path)
    cfg = raw["cfg"]
    config = dp_config(cfg)
    use_ema = bool(cfg.get("training", {}).get("use_ema", True))
    dicts = raw["state_dicts"]
    state = dicts.get("ema_model") if use_ema else dicts.get("model")
    if state is None:
        raise CheckpointError(f"{path}: state_dicts has no {'ema_model' if use_ema else 'model'} entry")
    try:
        norm = {
            k: {
                "scale": state[f"normalizer.params_dict.{k}.scale"].tolist(),
                "offset": state[f"normalizer.params_dict.{k}.offset"].tolist(),
            }
            for k in ("obs", "action")
        }
    except KeyError as e:
        raise CheckpointError(f"{path}: normalizer parameter {e} missing") from e
    config["normalizer"] = norm
    net = build_net(config)
    unet = {k[len("model.") :]: v for k, v in state.items() if k.startswith("model.")}
    missing, unexpected = net.load_state_dict(unet, strict=False)
    if missing or unexpected:
        raise CheckpointError(
            f"{path}: UNet weights do not match the cfg: missing {missing[:3]}, unexpected {unexpected[:3]}"
        )
    return DiffusionPolicy(config, net)
