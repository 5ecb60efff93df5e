"""Record a checkpoint's recommended Falcon parameters (per solver) in its config.json.

Usage: python scripts/set_falcon_defaults.py CKPT_DIR SOLVER key=value [key=value ...]
e.g.   python scripts/set_falcon_defaults.py checkpoints/pusht ddpm epsilon=0.05 delta=0.1 k_min=10 shift=true
`falcon eval` uses these values unless its options override them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from wrappers import FalconConfig


def parse(value: str):
    low = value.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(value)
    except ValueError:
        try:
            return float(value)
        except ValueError:
            return value


def main() -> None:
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    ckpt, solver, pairs = Path(sys.argv[1]), sys.argv[2], sys.argv[3:]
    params = FalconConfig(**{k: parse(v) for k, v in (p.split("=", 1) for p in pairs)}).to_dict()
    path = ckpt / "config.json"
    config = json.loads(path.read_text())
    config.setdefault("falcon", {})[solver] = params
    path.write_text(json.dumps(config, indent=1))
    print(f"{path}: falcon[{solver}] = {params}")


if __name__ == "__main__":
    main()
