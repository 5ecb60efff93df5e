"""Falcon's selection of a partially denoised start: Tweedie scoring, thresholding, temperature softmax."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass

import torch


@dataclass(frozen=True)
class FalconConfig:
    """Falcon's parameters (docs/algorithm.md).

    - ``epsilon``: distance threshold for a buffered latent to become a candidate.
    - ``delta``: exploration rate, the chance of a fresh full chain from Gaussian noise.
    - ``k_min``: only latents at train timestep ``>= k_min`` are scored.
    - ``buffer_size``: latents kept per env (|B|).
    - ``kappa``: temperature of ``P(x) ~ exp(-k(x) / kappa)`` over candidates (0 = greedy lowest k).
    - ``dist``: ``"rms"`` (root mean square over the overlap, default) or ``"l2"`` (the paper's norm).
    - ``shift``: this project's time-aligned reuse (off by default, the paper's scheme).
    - ``score_stride``: score every s-th eligible latent by noise level (1 = all, the paper's scheme); the
      scoring call's batch shrinks s-fold, which is what costs on a CPU.
    - ``max_scored``: score at most m latents per env and decision, the m least noisy ones at or above ``k_min``
      (0 = no cap, the paper's scheme): ``k_min`` places the window, ``max_scored`` sizes the scoring call.
    - ``recent_only``: score only the previous decision's chain (the latents stored at the latest step), not the
      older decisions' (False, the paper's scheme).

    The two CPU-aware options added after the others (``max_scored``, ``recent_only``) appear in ``to_dict`` only
    when set, so records and resumable logs made before them keep their identity.

    Example::

        >>> FalconConfig(epsilon=0.03, delta=0.1, k_min=20).buffer_size
        50
    """

    epsilon: float = 0.05
    delta: float = 0.1
    k_min: int = 10
    buffer_size: int = 50
    kappa: float = 1.0
    dist: str = "rms"
    shift: bool = False
    score_stride: int = 1
    max_scored: int = 0
    recent_only: bool = False

    def __post_init__(self) -> None:
        _check_real("epsilon", self.epsilon, low=0.0)
        _check_real("delta", self.delta, low=0.0, high=1.0)
        _check_real("kappa", self.kappa, low=0.0)
        _check_int("k_min", self.k_min, low=0)
        _check_int("buffer_size", self.buffer_size, low=1)
        _check_int("score_stride", self.score_stride, low=1)
        _check_int("max_scored", self.max_scored, low=0)
        for name in ("shift", "recent_only"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"FalconConfig.{name} must be True or False, got {getattr(self, name)!r}")
        if self.dist not in ("rms", "l2"):
            raise ValueError(f"FalconConfig.dist must be 'rms' or 'l2', got {self.dist!r}")

    def to_dict(self) -> dict:
        """Plain dict, for result files; the later options only where they differ from their defaults.

        >>> sorted(FalconConfig().to_dict())[-3:], FalconConfig(max_scored=4).to_dict()["max_scored"]
        (['kappa', 'score_stride', 'shift'], 4)
        """
        d = asdict(self)
        for name, default in _LATER_OPTIONS.items():
            if d[name] == default:
                del d[name]
        return d


_LATER_OPTIONS = {"max_scored": 0, "recent_only": False}  # left out of to_dict at their defaults


def _check_real(name: str, value: object, low: float, high: float = math.inf) -> None:
    """A finite real number in [low, high] (bools, strings and NaN refused, naming the option and the value)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"FalconConfig.{name} must be a finite number, got {value!r}")
    if not low <= value <= high:
        bounds = f">= {low:g}" if high == math.inf else f"in [{low:g}, {high:g}]"
        raise ValueError(f"FalconConfig.{name} must be {bounds}, got {value!r}")


def _check_int(name: str, value: object, low: int) -> None:
    """An integer >= low (2.5, '3' and True refused; 3.0 is not an integer either)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"FalconConfig.{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"FalconConfig.{name} must be >= {low}, got {value!r}")


def tweedie(latents: torch.Tensor, eps: torch.Tensor, alpha_bar: torch.Tensor, clip: float | None) -> torch.Tensor:
    """One-step estimate of the clean chunk: ``(x - sqrt(1 - abar) eps) / sqrt(abar)``, clipped like samples."""
    ab = alpha_bar[:, None, None]
    x0 = (latents - (1 - ab).sqrt() * eps) / ab.sqrt()
    return x0.clamp(-clip, clip) if clip is not None else x0


def chunk_distance(estimate: torch.Tensor, reference: torch.Tensor, dist: str = "rms") -> torch.Tensor:
    """Distance [E] between estimates [E, n, D] and one reference [n, D] (rms over elements, or l2)."""
    sq = (estimate - reference).square().flatten(1)
    return sq.mean(1).sqrt() if dist == "rms" else sq.sum(1).sqrt()


def shift_latents(
    latents: torch.Tensor,
    tail: torch.Tensor,
    alpha_bar: torch.Tensor,
    shift: torch.Tensor,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Move each latent [E, T_p, L] forward by ``shift`` [E] positions, filling the freed tail with a noisy
    held action ``sqrt(abar) * tail + sqrt(1 - abar) * z`` (a valid latent of the shifted clean chunk)."""
    e, horizon, _ = latents.shape
    pos = torch.arange(horizon)[None, :] + shift[:, None]
    inside = pos < horizon
    moved = torch.gather(latents, 1, pos.clamp(max=horizon - 1)[:, :, None].expand_as(latents))
    ab = alpha_bar[:, None, None]
    z = torch.randn(latents.shape, generator=generator)
    fill = ab.sqrt() * tail[:, None, :] + (1 - ab).sqrt() * z
    return torch.where(inside[:, :, None], moved, fill)


def select_start(
    distance: torch.Tensor,
    timestep: torch.Tensor,
    epsilon: float,
    kappa: float,
    generator: torch.Generator | None = None,
) -> tuple[int | None, int]:
    """Pick one candidate (``distance < epsilon``) with ``P ~ exp(-timestep / kappa)`` over candidates only.

    Returns (index into the scored entries or None when no candidate, number of candidates).
    """
    cand = torch.nonzero(distance < epsilon).flatten()
    n = len(cand)
    if n == 0:
        return None, 0
    if n == 1:
        return int(cand[0]), 1
    k = timestep[cand].to(torch.float64)
    if kappa == 0:
        weights = (k == k.min()).to(torch.float64)
    else:
        weights = torch.exp(-(k - k.min()) / kappa)
    pick = torch.multinomial(weights, 1, generator=generator)
    return int(cand[pick]), n
