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
import math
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
# data types only: no ``type`` or ``object``, from which a pickle could build classes
_BUILTIN_TYPES = {"str", "int", "float", "bool", "list", "dict", "tuple", "bytes", "NoneType", "set"}
ZIP_MAGIC = b"PK\x03\x04"
MAX_MEMBER_BYTES = 16 << 30  # the archive's members, in all (torch stores them uncompressed)
MAX_NODES = 1_000_000  # config objects visited when turning the OmegaConf stand-ins into plain values
MAX_DEPTH = 100  # config nesting


class _StorageType:
    """``torch.FloatStorage`` as a pickle names it: carries the dtype torch's loader reads, refuses to be built (a
    pickle calling ``FloatStorage(10**11)`` would allocate 400 GB)."""

    dtype = torch.float32

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        raise pickle.UnpicklingError("refused to construct torch.FloatStorage in a checkpoint's pickle")


def _defaultdict(factory: Any = None, *args: Any) -> collections.defaultdict:
    """``collections.defaultdict`` with a builtin data type (or nothing) as its factory."""
    if factory is not None and factory not in {getattr(builtins, n, None) for n in _BUILTIN_TYPES}:
        raise pickle.UnpicklingError(f"refused defaultdict factory {factory!r} in checkpoint")
    return collections.defaultdict(factory, *args)


def _rebuild_tensor(storage: Any, offset: int, size: tuple, stride: tuple, *args: Any) -> torch.Tensor:
    """torch's ``_rebuild_tensor_v2``, refused when the view reaches past its storage or repeats elements (a
    4-byte storage seen through stride 0 as 10^9 floats)."""
    ints = [offset, *size, *stride]
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ints):
        raise pickle.UnpicklingError(f"refused tensor view: offset {offset}, size {size}, stride {stride}")
    numel = math.prod(size)
    held = storage._size() if hasattr(storage, "_size") else len(storage)  # elements (TypedStorage)
    reach = offset + sum((n - 1) * st for n, st in zip(size, stride, strict=True)) + 1 if numel else 0
    if numel > held or reach > held or (numel > 1 and 0 in [st for n, st in zip(size, stride, strict=True) if n > 1]):
        raise pickle.UnpicklingError(
            f"refused tensor view of {numel} elements over a storage of {held} (size {size}, stride {stride})"
        )
    return torch._utils._rebuild_tensor_v2(storage, offset, size, stride, *args)


_SAFE = {
    ("collections", "OrderedDict"): collections.OrderedDict,
    ("collections", "defaultdict"): _defaultdict,
    ("_codecs", "encode"): _codecs.encode,
    ("typing", "Any"): typing.Any,
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor,
    ("torch", "FloatStorage"): _StorageType,
}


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


def to_plain(node: Any, budget: list[int] | None = None, depth: int = 0) -> Any:
    """OmegaConf stand-ins -> plain dicts, lists and values, within ``MAX_NODES`` objects and ``MAX_DEPTH`` levels
    (a config whose lists share themselves could otherwise take 2^depth steps, or never end).

    >>> to_plain({"a": [1, (2, 3)]})
    {'a': [1, [2, 3]]}
    >>> deep = []
    >>> for _ in range(200):
    ...     deep = [deep]
    >>> try:
    ...     to_plain(deep)
    ... except pickle.UnpicklingError as e:
    ...     print(e)
    config nested deeper than 100 levels
    """
    budget = [MAX_NODES] if budget is None else budget
    budget[0] -= 1
    if budget[0] < 0:
        raise pickle.UnpicklingError(f"config has more than {MAX_NODES} objects")
    if depth > MAX_DEPTH:
        raise pickle.UnpicklingError(f"config nested deeper than {MAX_DEPTH} levels")
    d = depth + 1
    if isinstance(node, _Inert):
        state = getattr(node, "state", {}) or {}
        if not isinstance(state, dict):
            raise pickle.UnpicklingError(f"an OmegaConf node's state is a {type(state).__name__}, not a dict")
        content = state.get("_content", state.get("_val"))
        if node.kind == "dict":
            return {k: to_plain(v, budget, d) for k, v in dict(content or {}).items()}
        if node.kind == "list":
            return [to_plain(v, budget, d) for v in list(content or [])]
        return to_plain(state.get("_val"), budget, d)
    if isinstance(node, dict):
        return {k: to_plain(v, budget, d) for k, v in node.items()}
    if isinstance(node, list | tuple):
        return [to_plain(v, budget, d) for v in node]
    return node


def check_archive(path: Path) -> None:
    """Refuse anything but a torch zip archive: the zip signature at offset 0 (the legacy pre-zip format runs a
    source-checking routine on objects from the pickle, and a zip appended to it would pass ``is_zipfile``), every
    member stored uncompressed as torch writes them (no zip bomb), one ``data.pkl``, bounded sizes."""
    with path.open("rb") as fh:
        if fh.read(4) != ZIP_MAGIC:
            raise CheckpointError(
                f"{path} is not a torch zip checkpoint (no zip signature at its start; the legacy pre-zip torch "
                "format is refused because loading it can run code)"
            )
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise CheckpointError(f"{path} is corrupt or truncated: {e}") from e
    packed = [i.filename for i in infos if i.compress_type != zipfile.ZIP_STORED]
    if packed:
        raise CheckpointError(f"{path}: member {packed[0]!r} is compressed; torch stores every member uncompressed")
    if sum(i.file_size for i in infos) > min(MAX_MEMBER_BYTES, path.stat().st_size):
        raise CheckpointError(f"{path}: its members claim more bytes than the file holds")
    if sum(i.filename.endswith("/data.pkl") or i.filename == "data.pkl" for i in infos) != 1:
        raise CheckpointError(f"{path}: not one data.pkl in the archive (not a torch checkpoint)")


def read_dp_checkpoint(path: str | Path) -> dict:
    """The checkpoint's payload with ``cfg`` as plain dicts and the ``pickles`` decoded (restricted too)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    check_archive(path)
    # torch.load(weights_only=True) cannot build the OmegaConf stand-ins a DP config needs; our own restricted
    # unpickler resolves only the globals listed above, each refusing what it cannot check
    try:
        payload = torch.load(path, map_location="cpu", pickle_module=_RestrictedPickle, weights_only=False)
        if not isinstance(payload, dict) or "cfg" not in payload or "state_dicts" not in payload:
            raise CheckpointError(f"{path} is not a Diffusion Policy workspace checkpoint (no cfg / state_dicts)")
        pickles = {}
        for k, v in dict(payload.get("pickles") or {}).items():
            if not isinstance(v, bytes):
                raise CheckpointError(f"{path}: pickles[{k!r}] should hold pickled bytes, got {type(v).__name__}")
            try:
                pickles[k] = RestrictedUnpickler(io.BytesIO(v)).load()
            except (pickle.UnpicklingError, EOFError, ValueError, TypeError, RecursionError) as e:
                raise CheckpointError(f"{path}: pickles[{k!r}]: {e}") from e
        cfg = to_plain(payload["cfg"])
    except CheckpointError:
        raise
    except pickle.UnpicklingError as e:
        raise CheckpointError(f"{path}: {e}") from e
    except RecursionError as e:
        raise CheckpointError(f"{path}: its pickle nests too deeply") from e
    except (RuntimeError, EOFError, zipfile.BadZipFile, KeyError, ValueError, TypeError, AttributeError) as e:
        raise CheckpointError(f"{path} is corrupt or not a Diffusion Policy checkpoint: {e}") from e
    if not isinstance(cfg, dict) or not isinstance(payload["state_dicts"], dict):
        raise CheckpointError(f"{path}: cfg and state_dicts must be mappings")
    return {"cfg": cfg, "state_dicts": payload["state_dicts"], "pickles": pickles}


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
    from .config_schema import check_weights, validate_config

    validate_config(config, path)
    unet = {k[len("model.") :]: v for k, v in state.items() if k.startswith("model.")}
    with torch.device("meta"):
        expected = build_net(config).state_dict()
    check_weights(unet, expected, path)
    net = build_net(config)
    net.load_state_dict(unet)
    return DiffusionPolicy(config, net)
