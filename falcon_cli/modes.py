"""Multimodality measures: mode frequencies, their entropy, and the Jensen-Shannon divergence with a bootstrap CI.

A *mode* is a discrete label per episode (BlockPush: which block entered which target first, e.g. ``"1-2"``);
episodes that reach no mode carry ``None`` and are left out of the distributions.
"""

from __future__ import annotations

import numpy as np


def mode_counts(modes: list[str | None], labels: tuple[str, ...]) -> np.ndarray:
    """How many episodes ended in each of ``labels`` (episodes without a mode are not counted)."""
    return np.array([sum(m == label for m in modes) for label in labels], dtype=float)


def entropy_bits(counts: np.ndarray) -> float:
    """Shannon entropy (bits) of the distribution ``counts / counts.sum()``; 0 for an empty one."""
    total = counts.sum()
    if total == 0:
        return 0.0
    p = counts[counts > 0] / total
    return float(-(p * np.log2(p)).sum())


def jensen_shannon_bits(p_counts: np.ndarray, q_counts: np.ndarray) -> float:
    """Jensen-Shannon divergence (bits, in [0, 1]) between two count vectors over the same labels."""
    if p_counts.sum() == 0 or q_counts.sum() == 0:
        return float("nan")
    p, q = p_counts / p_counts.sum(), q_counts / q_counts.sum()
    m = (p + q) / 2
    return entropy_bits(m) - (entropy_bits(p) + entropy_bits(q)) / 2


def bootstrap_jsd(
    a: list[str | None], b: list[str | None], labels: tuple[str, ...], draws: int = 2000, seed: int = 0
) -> tuple[float, tuple[float, float]]:
    """JSD between the mode distributions of episode lists ``a`` and ``b``, with a 95% percentile bootstrap CI.

    Each draw resamples the episodes of both arms with replacement (episodes without a mode included, so the
    number of moded episodes varies as it would between runs).
    """
    rng = np.random.default_rng(seed)
    index = {label: i for i, label in enumerate(labels)}

    def codes(modes: list[str | None]) -> np.ndarray:
        return np.array([index.get(m, len(labels)) if m is not None else len(labels) for m in modes])

    ca, cb = codes(a), codes(b)
    point = jensen_shannon_bits(mode_counts(a, labels), mode_counts(b, labels))
    stats = []
    for _ in range(draws):
        ra = np.bincount(ca[rng.integers(0, len(ca), len(ca))], minlength=len(labels) + 1)[: len(labels)]
        rb = np.bincount(cb[rng.integers(0, len(cb), len(cb))], minlength=len(labels) + 1)[: len(labels)]
        value = jensen_shannon_bits(ra.astype(float), rb.astype(float))
        if not np.isnan(value):
            stats.append(value)
    if not stats:
        return point, (float("nan"), float("nan"))
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return point, (float(lo), float(hi))


def permutation_p(
    a: list[str | None], b: list[str | None], labels: tuple[str, ...], draws: int = 2000, seed: int = 0
) -> float:
    """p-value of "both arms draw modes from one distribution": how often shuffled arm labels give a JSD as large.

    The JSD of two finite samples is positive even when their sources agree, so its CI never holds 0; this test
    says whether the observed JSD is larger than sampling alone makes it.
    """
    rng = np.random.default_rng(seed)
    index = {label: i for i, label in enumerate(labels)}
    codes = np.array([index[m] for m in a + b if m in index], dtype=int)
    na = sum(m in index for m in a)
    observed = jensen_shannon_bits(mode_counts(a, labels), mode_counts(b, labels))
    if np.isnan(observed):
        return float("nan")
    hits = 0
    for _ in range(draws):
        perm = rng.permutation(codes)
        ca = np.bincount(perm[:na], minlength=len(labels)).astype(float)
        cb = np.bincount(perm[na:], minlength=len(labels)).astype(float)
        hits += jensen_shannon_bits(ca, cb) >= observed - 1e-12
    return (hits + 1) / (draws + 1)


def mode_report(modes: list[str | None], labels: tuple[str, ...]) -> dict:
    """Frequencies (over all episodes and over moded ones), entropy in bits, and how many had no mode."""
    counts = mode_counts(modes, labels)
    moded = counts.sum()
    return {
        "labels": list(labels),
        "counts": counts.astype(int).tolist(),
        "freq": (counts / moded).tolist() if moded else [0.0] * len(labels),
        "no_mode": len(modes) - int(moded),
        "entropy_bits": entropy_bits(counts),
        "max_entropy_bits": float(np.log2(len(labels))),
    }
