"""The tuner's final: before a winner is named, the near-ties are run again, interleaved on the final seeds, and a
Falcon setting that never reused a chunk stands as its plain solver.

Why: the search ranks each trial by the compute it measured when it ran, and on a busy machine two runs of the same
configuration differ by 10-20% in wall-clock. On Lift (2026-12-22, a training on the other core) the search named
"DDIM-2 Falcon" the winner at 4.2 ms per env step against plain DDIM-2's 4.9, yet that Falcon setting scored and
reused nothing (its epsilon never admitted a chunk): the same sampler as plain DDIM-2, faster only by noise. So:

1. **Fold the inert.** A kept Falcon trial whose final rung reused no chunk (``reuse_rate`` 0) is replaced by the
   plain configuration on the same solver, steps and T_a: Falcon's parameters there buy nothing and cost its
   overhead (and the scoring calls, when it scored).
2. **Re-measure the near-ties.** The kept configurations within ``tie`` (10%) of the fastest (after folding; at
   most ``limit``) run again on the final seeds, in ``blocks`` blocks with the order rotated per block, so a slow
   spell of the machine falls on all of them alike. Their success is checked against the reference on the same
   seeds again (a folded plain configuration never ran in the search), and the least compute wins; an exact tie goes
   to plain, the simpler sampler.

With one finalist that the search already ran to the end, nothing runs again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict

from ..bench.frontier import Point
from .paired import paired_check
from .search import Evaluate

TIE = 0.10
LIMIT = 4
BLOCKS = 5


def is_inert(record: dict) -> bool:
    """A Falcon trial whose final rung reused no chunk: Falcon did nothing but cost its overhead.

    >>> rung = {"summary": {"reuse_rate": 0.0}}
    >>> is_inert({"point": {"kind": "Falcon"}, "last_rung": rung})
    True
    >>> is_inert({"point": {"kind": "plain"}, "last_rung": rung})
    False
    """
    reuse = ((record.get("last_rung") or {}).get("summary") or {}).get("reuse_rate")
    return record["point"]["kind"] == "Falcon" and reuse == 0


def as_plain(point: Point) -> Point:
    """The plain configuration on the same solver, steps and T_a.

    >>> as_plain(Point("Falcon", "ddim", 2, 8, {"epsilon": 0.5}, setting="tuned")).label
    'ddim-2 plain, T_a 8'
    """
    return Point("plain", point.solver, point.steps, point.action_steps)


def finalists(records: Sequence[dict], tie: float = TIE, limit: int = LIMIT) -> list[tuple[Point, dict]]:
    """The kept configurations within ``tie`` of the least compute, inert Falcon folded into plain, fastest first,
    each once, at most ``limit``; each with the search record it comes from (the fastest of its repeats).

    >>> def rec(n, kind, steps, value, reuse):
    ...     point = {"kind": kind, "solver": "ddim", "steps": steps, "action_steps": 8, "falcon": None, "warm": None,
    ...              "setting": ""}
    ...     if kind == "Falcon":
    ...         point.update(falcon={"epsilon": 0.5}, setting="tuned")
    ...     return {"number": n, "verdict": "kept", "value": value, "point": point,
    ...             "last_rung": {"summary": {"reuse_rate": reuse}}}
    >>> records = [rec(0, "Falcon", 2, 4.2, 0.0), rec(1, "plain", 2, 4.9, 0.0), rec(2, "plain", 3, 4.5, 0.0),
    ...            rec(3, "plain", 8, 9.0, 0.0)]
    >>> [(p.label, r["number"]) for p, r in finalists(records)]
    [('ddim-2 plain, T_a 8', 0), ('ddim-3 plain, T_a 8', 2)]
    """
    if tie < 0 or limit < 1:
        raise ValueError(f"need tie >= 0 and limit >= 1, got tie={tie} and limit={limit}")
    kept = sorted((r for r in records if r["verdict"] == "kept"), key=lambda r: (r["value"], r["number"]))
    if not kept:
        return []
    bound = kept[0]["value"] * (1 + tie)
    out: dict[str, tuple[Point, dict]] = {}
    for r in kept:
        if r["value"] > bound or len(out) == limit:
            break
        point = Point(**r["point"])
        point = as_plain(point) if is_inert(r) else point
        out.setdefault(point.label, (point, r))
    return list(out.values())


def run_final(
    candidates: Sequence[tuple[Point, dict]],
    seeds: list[int],
    reference_success: Sequence[bool],
    evaluate: Evaluate,
    measure: str,
    margin: float = 0.02,
    alpha: float = 0.05,
    blocks: int = BLOCKS,
) -> list[dict]:
    """Run ``candidates`` on ``seeds`` interleaved in ``blocks`` (order rotated per block), then each on all of them
    (answered from the final's episode log), and return their records, winner first: constraint passed, least
    ``measure``, plain before the rest on a tie. A record: label, point, the search trial it stands for
    (``from_trial``, ``folded`` when inert Falcon became plain), summary and paired check on ``seeds``, ``ok``."""
    n = len(candidates)
    if n == 0:
        return []
    point0, source0 = candidates[0]
    settled = n == 1 and source0["point"] == asdict(point0) and source0["last_rung"]["seeds"] == len(seeds)
    out = []
    if settled:  # one finalist, and the search ran it to the end: nothing to compare it with
        rung = source0["last_rung"]
        out.append(_record(point0, source0, len(seeds), rung["summary"], rung["paired"], True, False, measure))
        return out
    size = -(-len(seeds) // max(1, min(blocks, len(seeds))))
    for b, start in enumerate(range(0, len(seeds), size)):
        for point, _ in [*candidates[b % n :], *candidates[: b % n]]:
            evaluate(point, seeds[start : start + size])
    for point, source in candidates:
        success, summary = evaluate(point, seeds)
        check = paired_check(success, reference_success, margin, alpha, final=True)
        out.append(_record(point, source, len(seeds), summary, check.to_dict(), check.ok, True, measure))
    out.sort(key=lambda r: (not r["ok"], r["value"], r["point"]["kind"] != "plain", r["from_trial"]))
    return out


def _record(
    point: Point, source: dict, seeds: int, summary: dict, paired: dict, ok: bool, remeasured: bool, measure: str
) -> dict:
    return {
        "label": point.label,
        "point": asdict(point),
        "from_trial": source["number"],
        "folded": source["point"] != asdict(point),
        "search_value": source["value"],
        "remeasured": remeasured,
        "seeds": seeds,
        "summary": summary,
        "paired": paired,
        "ok": ok,
        "value": float(summary[measure]),
    }


def winner_record(final: Sequence[dict]) -> dict | None:
    """The final's winner in the shape of a search record (``label``, ``point``, ``value``, ``last_rung``), or None
    when no finalist kept the constraint."""
    if not final or not final[0]["ok"]:
        return None
    w = final[0]
    rung = {"seeds": w["seeds"], "summary": w["summary"], "paired": w["paired"]}
    return {"number": w["from_trial"], "label": w["label"], "point": w["point"], "verdict": "kept",
            "value": w["value"], "last_rung": rung, "final": True, "folded": w["folded"]}  # fmt: skip


__all__ = ["BLOCKS", "LIMIT", "TIE", "as_plain", "finalists", "is_inert", "run_final", "winner_record"]
