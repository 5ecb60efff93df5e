"""The tuner's constraint: is a candidate's success worse than the reference's, on the same (paired) seeds?

Both ran the same seeds, so only the discordant seeds carry information: ``losses`` where the reference succeeded
and the candidate did not, ``wins`` the other way round. Under "the candidate is as good" a discordant seed is a
loss with probability 1/2, so the one-sided exact sign test (McNemar's exact test) of "candidate worse" has p-value
P(X >= losses), X ~ Binomial(wins + losses, 1/2). A candidate is rejected at any rung when that p-value is below
``alpha``; at the final rung it must also be within ``margin`` of the reference's success rate (the point
estimate), so a configuration that loses more than 2 points on the final seeds never wins.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class PairedResult:
    """The paired comparison of one candidate with the reference on the same seeds."""

    seeds: int
    wins: int
    losses: int
    difference: float  # candidate success rate - reference success rate
    p_worse: float  # one-sided exact sign test of "the candidate is worse"
    ok: bool

    def to_dict(self) -> dict:
        return asdict(self)


def sign_test_p(losses: int, wins: int) -> float:
    """P(X >= losses) for X ~ Binomial(losses + wins, 1/2): the one-sided exact p-value of "worse".

    >>> sign_test_p(0, 0), round(sign_test_p(5, 0), 4), round(sign_test_p(3, 3), 4)
    (1.0, 0.0312, 0.6562)
    """
    n = losses + wins
    return sum(math.comb(n, k) for k in range(losses, n + 1)) / 2**n


def paired_check(
    candidate: Sequence[bool], reference: Sequence[bool], margin: float = 0.02, alpha: float = 0.05, final: bool = False
) -> PairedResult:
    """Compare per-seed successes (same seeds, same order); ``final``: also require the point estimate.

    >>> paired_check([1, 1, 1, 0, 1], [1, 1, 1, 1, 1]).ok  # one loss in 5: not evidence of worse
    True
    >>> paired_check([1, 1, 1, 0, 1], [1, 1, 1, 1, 1], final=True).ok  # but 20 points down at the end
    False
    >>> paired_check([0] * 6 + [1] * 4, [1] * 10).p_worse < 0.05  # six losses, no win
    True
    """
    if len(candidate) != len(reference) or not candidate:
        raise ValueError(f"need the same non-empty seeds for both, got {len(candidate)} and {len(reference)}")
    wins = sum(bool(c) and not bool(r) for c, r in zip(candidate, reference, strict=True))
    losses = sum(bool(r) and not bool(c) for c, r in zip(candidate, reference, strict=True))
    n = len(candidate)
    diff = (wins - losses) / n
    p = sign_test_p(losses, wins)
    ok = p >= alpha and (not final or diff >= -margin - 1e-12)
    return PairedResult(n, wins, losses, diff, p, ok)
