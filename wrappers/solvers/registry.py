"""The one registry of solvers: names, aliases, default steps, options.

Everything that names a solver (the agent, ``sample_chunk``, the CLI's ``--solver``, the benchmarks, plots) looks it
up here, so a name means the same everywhere and adding a solver is one class file plus one entry below.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names are read without torch (the CLI's --help); the classes load when a solver is made
    import torch

    from .base import Solver

_COMMON = {
    "timestep_spacing": "how the grid is laid over the train steps: leading | trailing | linspace",
    "steps_offset": "added to every grid timestep (diffusers' steps_offset)",
    "clip_sample": "clip the predicted clean sample to [-clip_sample_range, clip_sample_range]",
    "clip_sample_range": "the clip bound",
}


@dataclass(frozen=True)
class SolverInfo:
    """One registered solver.

    Args:
        name: the canonical name (used in results, configs and checkpoints' recommended parameters).
        label: how reports print it.
        cls_path: ``module:Class`` of the ``Solver`` subclass, imported when first used (``cls``).
        aliases: other names users may type (case-insensitive).
        default_steps: inference steps when none are given; None means every train step (DDPM's ancestral chain).
        options: the keyword options the class takes besides the schedule and steps, with what each does.
    """

    name: str
    label: str
    cls_path: str
    aliases: tuple[str, ...]
    default_steps: int | None
    options: MappingProxyType

    @property
    def cls(self) -> type[Solver]:
        """The ``Solver`` subclass (imported on first use).

        >>> solver_info("ddim").cls.__name__
        'DDIMSolver'
        """
        module, _, name = self.cls_path.partition(":")
        return getattr(importlib.import_module(module), name)

    def steps(self, num_train_timesteps: int, num_inference_steps: int | None = None) -> int:
        """The step count a run uses: ``num_inference_steps`` or the default for a ``num_train_timesteps`` schedule.

        >>> solver_info("ddpm").steps(100), solver_info("ddim").steps(100), solver_info("ddim").steps(100, 8)
        (100, 16, 8)
        """
        if num_inference_steps is not None:
            return int(num_inference_steps)
        return int(self.default_steps or num_train_timesteps)


def _info(name, label, cls, aliases, default_steps, extra) -> SolverInfo:
    return SolverInfo(
        name, label, f"wrappers.solvers.{cls}", aliases, default_steps, MappingProxyType({**_COMMON, **extra})
    )


SOLVER_REGISTRY: dict[str, SolverInfo] = {
    s.name: s
    for s in (
        _info("ddpm", "DDPM", "ddpm:DDPMSolver", (), None, {}),
        _info(
            "ddim",
            "DDIM",
            "ddim:DDIMSolver",
            (),
            16,
            {
                "eta": "0 deterministic (DDIM), 1 as stochastic as DDPM",
                "set_alpha_to_one": "the final step's alpha_bar is 1 (else alphas_cumprod[0])",
            },
        ),
        _info(
            "dpmsolver++",
            "DPM-Solver++",
            "dpm_solver:DPMSolverPP",
            ("dpmsolver", "dpm", "dpm-solver++"),
            16,
            {
                "final_sigmas_type": "zero (denoise fully at the last step) | sigma_min",
                "lower_order_final": "first-order final steps for short grids (stabler under 15 steps)",
                "euler_at_final": "an Euler final step",
            },
        ),
    )
}
_BY_NAME = {alias: s for s in SOLVER_REGISTRY.values() for alias in (s.name, *s.aliases)}
SOLVER_CHOICES: tuple[str, ...] = tuple(_BY_NAME)  # every accepted name, canonical ones first per solver


def solver_info(name: str) -> SolverInfo:
    """The registered solver called ``name`` (canonical or alias, any case); ValueError naming the choices.

    >>> solver_info("DPMSolver").name
    'dpmsolver++'
    """
    info = _BY_NAME.get(str(name).strip().lower())
    if info is None:
        raise ValueError(f"unknown solver {name!r}; choose one of {', '.join(SOLVER_CHOICES)}")
    return info


def scheduler_options(name: str, scheduler_config: dict[str, Any]) -> dict[str, Any]:
    """The entries of a checkpoint's scheduler config that solver ``name`` takes (one config serves every solver,
    so keys of other solvers, e.g. DDIM's ``set_alpha_to_one`` for DDPM, are left out here, on purpose).

    >>> scheduler_options("ddpm", {"set_alpha_to_one": True, "steps_offset": 1})
    {'steps_offset': 1}
    """
    opts = solver_info(name).options
    return {k: v for k, v in scheduler_config.items() if k in opts}


def make_solver(
    name: str, alphas_cumprod: torch.Tensor, num_inference_steps: int | None = None, **options: Any
) -> Solver:
    """Build a registered solver by name over a training schedule.

    Args:
        name: ``ddpm``, ``ddim`` or ``dpmsolver++`` (or an alias, e.g. ``dpmsolver``).
        alphas_cumprod: the training schedule's cumulative alphas [K].
        num_inference_steps: grid size; None means the solver's default (all K train steps for DDPM, 16 otherwise).
        **options: the solver's options (``solver_info(name).options``); an unknown one is refused. To pass a
            checkpoint's scheduler config, filter it with ``scheduler_options`` first.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> make_solver("dpmsolver++", make_alphas_cumprod(100), 16).num_steps
        16
        >>> make_solver("ddpm", make_alphas_cumprod(100), eta=0.5)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: DDPM takes no option 'eta'; its options: timestep_spacing, ...
    """
    info = solver_info(name)
    unknown = sorted(set(options) - set(info.options))
    if unknown:
        raise ValueError(f"{info.label} takes no option {unknown[0]!r}; its options: {', '.join(info.options)}")
    return info.cls(alphas_cumprod, info.steps(len(alphas_cumprod), num_inference_steps), **options)
