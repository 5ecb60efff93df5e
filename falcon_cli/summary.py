"""Aggregates of episode records: success with its Wilson interval, score, NFE, latency, memory, modes."""

from __future__ import annotations

import math

import numpy as np

from .modes import mode_report


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson interval of a success rate."""
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def progress_keys(episode: dict) -> list[str]:
    """The partial-success rates an env's episodes carry, in order: the paper's ``p1``, ``p2`` (BlockPush) and
    ``p1``-``p4`` (Kitchen); ours, ``p1`` (Transport, ToolHang: a milestone reached).

    >>> progress_keys({"p2": True, "p1": True, "seed": 0, "steps": 9})
    ['p1', 'p2']
    """
    return sorted(k for k in episode if len(k) == 2 and k[0] == "p" and k[1].isdigit())


def summarize(episodes: list[dict], full_steps: int, modes: tuple[str, ...] = ()) -> dict:
    """Aggregate episode records: score, success with CI, NFE (denoise/scoring/total), latency, memory, modes."""
    decisions = [d for e in episodes for d in e["decisions"]]
    nfe = np.array([d["nfe"] for d in decisions], dtype=float)
    lat = np.array([d["latency_ms"] for d in decisions], dtype=float)
    k = sum(e["success"] for e in episodes)
    lo, hi = wilson(k, len(episodes))
    scores = np.array([e["score"] for e in episodes])
    reused = [d for d in decisions if d["source_step"] is not None]
    actions = sum(e.get("actions", e["steps"]) for e in episodes)  # records before "actions" existed: = steps
    return {
        "episodes": len(episodes),
        "mean_score": float(scores.mean()),
        "score_ci95": float(1.96 * scores.std(ddof=1) / math.sqrt(len(scores))) if len(scores) > 1 else 0.0,
        "success_rate": k / len(episodes),
        "success_ci95": [lo, hi],
        "nfe_mean": float(nfe.mean()),
        "nfe_std": float(nfe.std()),
        "nfe_denoise_mean": float(np.mean([d["nfe_denoise"] for d in decisions])),
        "nfe_denoise_std": float(np.std([d["nfe_denoise"] for d in decisions])),
        "nfe_score_mean": float(np.mean([d["nfe_score"] for d in decisions])),
        "score_batch_mean": float(np.mean([d["score_batch"] for d in decisions])),
        "speedup": float(full_steps / nfe.mean()),
        # per env step (policy step), the unit that compares configurations with different T_a
        "nfe_per_step": float(nfe.sum() / max(1, actions)),
        "policy_ms_per_step": float(lat.sum() / max(1, actions)),
        "latency_ms_p50": float(np.percentile(lat, 50)),
        "latency_ms_p95": float(np.percentile(lat, 95)),
        "latency_ms_mean": float(lat.mean()),
        "falcon_ms_mean": float(np.mean([d["falcon_ms"] or 0.0 for d in decisions])),
        "score_net_ms_mean": float(np.mean([d["score_net_ms"] or 0.0 for d in decisions])),
        "reuse_rate": len(reused) / len(decisions),
        "explore_rate": float(np.mean([bool(d["explored"]) for d in decisions])),
        "decisions": len(decisions),
        "wall_s": float(sum(e["wall_s"] for e in episodes)),
        "buffer_kb_max": max(e["buffer_bytes"] for e in episodes) / 1024,
        "peak_rss_mb": max(e["max_rss_mb"] for e in episodes),
        **{k: float(np.mean([e[k] for e in episodes])) for k in progress_keys(episodes[0])},
        **({"modes": mode_report([e.get("mode") for e in episodes], modes)} if modes else {}),
    }
