"""``falcon tune --write``: the winner becomes the checkpoint's recommended configuration.

``config.json`` gains a ``tuning`` key: the winning configuration (``best``: solver, steps, T_a, Falcon's parameters
or null for a plain solver, the warm start's K or null) and how it was found (objective, reference, seeds, trials,
date, machine, command). For a Falcon winner, its parameters also become the checkpoint's recommended ones for that
solver (``falcon.SOLVER``), the values ``falcon eval`` uses when no option overrides them; ``falcon eval ENV`` with
no ``--solver`` runs the winning configuration (``tuned_defaults``).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..bench.frontier import Point


def best_of(config: dict[str, Any]) -> Point | None:
    """The tuned configuration a checkpoint's config records, or None.

    >>> best_of({"tuning": {"best": {"kind": "plain", "solver": "ddim", "steps": 8, "action_steps": 4}}}).label
    'ddim-8 plain, T_a 4'
    >>> best_of({}) is None
    True
    """
    best = (config.get("tuning") or {}).get("best")
    if not best:
        return None
    return Point(**best)


def write_tuning(ckpt: Path, best: Point, record: dict[str, Any]) -> Path:
    """Store ``best`` and its tuning ``record`` in ``ckpt/config.json`` (our checkpoint directory) and return it."""
    from checkpoints import CheckpointError

    path = Path(ckpt) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"--write needs one of our checkpoint directories (config.json + weights); got {ckpt}")
    config = json.loads(path.read_text())
    config["tuning"] = {"best": asdict(best), **record}
    if best.falcon is not None:
        config.setdefault("falcon", {})[best.solver] = dict(best.falcon)
    path.write_text(json.dumps(config, indent=1) + "\n")
    return path
