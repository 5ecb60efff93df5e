"""What the agent records per decision: one typed record per env decision, and running totals that never grow."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(slots=True)
class DecisionRecord:
    """One env's decision: where its chain started, what it cost and how long it took. One schema on every path.

    Who sets what: every path (plain, Falcon, warm start) sets the identity, cost and timing fields; the
    Falcon-only fields (``explored``, ``empty_candidates``, ``candidates``, ``min_distance``, ``score_*``) keep
    their defaults (``False``, ``False``, ``0``, ``None``, ``0``) on the plain and warm-start paths, and on a
    Falcon decision that did not score (explored, or no buffered latent at ``k_min`` or above).

    Identity
        - ``env``: the env's row in the batch passed to ``act`` (0 for a single env).
        - ``step``: the env step the decision was made at (env steps since that env's last reset).
        - ``decision``: the env's decision count before this one (0 = the episode's first decision).

    Cost, in network evaluations (NFE; one row of a batched call counts once per env)
        - ``nfe``: ``nfe_denoise + nfe_score``.
        - ``nfe_denoise``: solver steps run, which equals ``start_index``.
        - ``nfe_score``: 1 when the env's buffered latents went through the scoring call, else 0.
        - ``score_batch``: latents of this env scored in that call (0 when none).
        - ``score_call_batch``: rows of the whole scoring call, over all envs that decided together (0 when
          this env did not score).
        - ``batch_envs``: envs that decided together in this ``act`` (they share the network calls).

    Start
        - ``start_index``: grid index the chain started at (``solver.num_steps`` = fresh Gaussian noise).
        - ``start_timestep``: train timestep of that grid index.
        - ``source_step``: ``step`` of the decision whose latent (Falcon) or chunk/chain (warm start) this one
          restarted from; ``None`` for a fresh chain.

    Falcon's selection
        - ``explored``: Falcon ran a fresh chain by exploration (probability ``delta``) or because there is no
          reference yet (the episode's first decision); ``False`` on the plain and warm-start paths.
        - ``empty_candidates``: Falcon scored nothing or no scored latent passed ``epsilon`` (a fresh chain).
        - ``candidates``: scored latents whose distance to the reference was below ``epsilon``.
        - ``min_distance``: the smallest such distance (``FalconConfig.dist``, normalized action units);
          ``None`` when nothing was scored.

    Timing, in milliseconds of wall time (``latency_ms``, ``falcon_ms`` and ``score_net_ms`` are per ``act``
    call, shared by the ``batch_envs`` envs that decided together)
        - ``latency_ms``: the whole decision: start selection, scoring call, denoising, bookkeeping.
        - ``falcon_ms``: the agent's own bookkeeping around the chain: exploration draws, buffer filter, shifts,
          Tweedie estimates, distances, selection, start latents, storing latents (the scoring network call and
          the denoising excluded).
        - ``score_net_ms``: the scoring network call (0 when there was none).

    Example::

        >>> r = DecisionRecord(env=0, step=8, decision=1, nfe_denoise=12, start_index=12, start_timestep=11)
        >>> r.nfe_score, r.source_step, r.min_distance
        (0, None, None)
        >>> sorted(r.to_dict())[:3]
        ['batch_envs', 'candidates', 'decision']
    """

    env: int
    step: int
    decision: int
    nfe: int = 0
    nfe_denoise: int = 0
    nfe_score: int = 0
    score_batch: int = 0
    score_call_batch: int = 0
    batch_envs: int = 1
    start_index: int = 0
    start_timestep: int = 0
    source_step: int | None = None
    explored: bool = False
    empty_candidates: bool = False
    candidates: int = 0
    min_distance: float | None = None
    latency_ms: float = 0.0
    falcon_ms: float = 0.0
    score_net_ms: float = 0.0

    def to_dict(self) -> dict:
        """Plain dict of every field (the ``decision_stats`` entry), for result files."""
        return {name: getattr(self, name) for name in FIELDS}


FIELDS: tuple[str, ...] = tuple(f.name for f in fields(DecisionRecord))


@dataclass(slots=True)
class DecisionTotals:
    """Running sums over every recorded decision (constant size, unlike the window of records).

    ``decisions`` counts env decisions; ``nfe``, ``nfe_denoise``, ``nfe_score`` and ``latency_ms`` are sums of
    the records' fields; ``reused`` counts decisions that restarted from earlier work (``source_step`` set),
    ``explored`` those Falcon explored. The means are NaN before the first decision.

    Example::

        >>> t = DecisionTotals()
        >>> t.add(DecisionRecord(env=0, step=0, decision=0, nfe=16, nfe_denoise=16))
        >>> t.add(DecisionRecord(env=0, step=8, decision=1, nfe=5, nfe_denoise=4, nfe_score=1, source_step=0))
        >>> t.decisions, t.mean_nfe, t.reuse_rate
        (2, 10.5, 0.5)
    """

    decisions: int = 0
    nfe: int = 0
    nfe_denoise: int = 0
    nfe_score: int = 0
    reused: int = 0
    explored: int = 0
    latency_ms: float = 0.0

    def add(self, r: DecisionRecord) -> None:
        """Count one decision."""
        self.decisions += 1
        self.nfe += r.nfe
        self.nfe_denoise += r.nfe_denoise
        self.nfe_score += r.nfe_score
        self.reused += r.source_step is not None
        self.explored += r.explored
        self.latency_ms += r.latency_ms

    @property
    def mean_nfe(self) -> float:
        """Mean NFE per decision (scoring call included)."""
        return self.nfe / self.decisions if self.decisions else math.nan

    @property
    def mean_latency_ms(self) -> float:
        """Mean wall time of a decision (ms)."""
        return self.latency_ms / self.decisions if self.decisions else math.nan

    @property
    def reuse_rate(self) -> float:
        """Share of decisions that restarted from earlier work."""
        return self.reused / self.decisions if self.decisions else math.nan

    def to_dict(self) -> dict:
        """Plain dict of the sums and the means."""
        return {
            "decisions": self.decisions,
            "nfe": self.nfe,
            "nfe_denoise": self.nfe_denoise,
            "nfe_score": self.nfe_score,
            "reused": self.reused,
            "explored": self.explored,
            "latency_ms": self.latency_ms,
            "mean_nfe": self.mean_nfe,
            "mean_latency_ms": self.mean_latency_ms,
            "reuse_rate": self.reuse_rate,
        }
