"""Compare two `falcon eval --json` results on the same seeds, timings aside: a refactor must leave them equal.

Usage: python scripts/eval_json_diff.py BEFORE.json AFTER.json   (exit 0: equal; 1: the differences are listed)

Ignored: wall-clock and memory measures (they vary run to run) and the checkpoint's path (a copy of the tree may
sit elsewhere). Everything else (actions' consequences: scores, success, steps, paths, every decision's NFE, start
index, candidates, distances) must match exactly.
"""

from __future__ import annotations

import json
import sys
from typing import Any

TIMING = {
    "latency_ms",
    "falcon_ms",
    "score_net_ms",
    "wall_s",
    "max_rss_mb",
    "latency_ms_p50",
    "latency_ms_p95",
    "latency_ms_mean",
    "falcon_ms_mean",
    "score_net_ms_mean",
    "peak_rss_mb",
    "checkpoint",
}


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    """Paths where ``a`` and ``b`` differ, skipping the keys in ``TIMING``.

    >>> differences({"x": [1, 2], "wall_s": 3}, {"x": [1, 3], "wall_s": 4})
    ['x[1]: 2 != 3']
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in TIMING:
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k}: only in {'after' if k in b else 'before'}")
            else:
                out += differences(a[k], b[k], f"{path}.{k}" if path else k)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in differences(x, y, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2])
        return 2
    before, after = (json.loads(open(p).read()) for p in argv)
    diffs = differences(before, after)
    for d in diffs[:50]:
        print(d)
    print(f"{len(diffs)} difference(s)" if diffs else "equal (timings aside)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
