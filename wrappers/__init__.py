"""Falcon's core: policy protocol, solvers with restarts, latent buffer, and the action-chunk agent.

Depends on torch, numpy and gymnasium only; knows nothing of envs or the CLI.
"""

from ._lazy import lazy_attributes

_LAZY = {  # name -> submodule, imported on first use (``import wrappers`` alone imports no torch)
    "FalconActionChunkWrapper": "agent",
    "LatentBuffer": "buffer",
    "DecisionRecord": "decision",
    "DecisionTotals": "decision",
    "FalconConfig": "falcon",
    "chunk_distance": "falcon",
    "select_start": "falcon",
    "shift_latents": "falcon",
    "tweedie": "falcon",
    "ChunkedDiffusionPolicy": "protocol",
    "FalconInputError": "protocol",
    "PolicySpec": "protocol",
    "denoise": "sampling",
    "sample_chunk": "sampling",
    "make_alphas_cumprod": "schedule",
    "DDIMSolver": "solvers",
    "DDPMSolver": "solvers",
    "DPMSolverPP": "solvers",
    "Solver": "solvers",
    "make_solver": "solvers",
    "WarmStartConfig": "warm_start",
}


__all__ = [
    "ChunkedDiffusionPolicy",
    "DDIMSolver",
    "DDPMSolver",
    "DPMSolverPP",
    "DecisionRecord",
    "DecisionTotals",
    "FalconActionChunkWrapper",
    "FalconConfig",
    "FalconInputError",
    "LatentBuffer",
    "PolicySpec",
    "Solver",
    "WarmStartConfig",
    "chunk_distance",
    "denoise",
    "make_alphas_cumprod",
    "make_solver",
    "sample_chunk",
    "select_start",
    "shift_latents",
    "tweedie",
]

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__)
