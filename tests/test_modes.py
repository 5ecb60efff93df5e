"""Multimodality measures: entropy, Jensen-Shannon divergence, its bootstrap CI and permutation test."""

from __future__ import annotations

import numpy as np

from envs.blockpush import blockpush_outcome, unique_reward_sum
from falcon_cli.modes import bootstrap_jsd, entropy_bits, jensen_shannon_bits, mode_counts, mode_report, permutation_p

LABELS = ("1-1", "1-2", "2-1", "2-2")


def test_entropy_of_known_distributions():
    assert entropy_bits(np.array([5.0, 5, 5, 5])) == 2.0
    assert entropy_bits(np.array([7.0, 0, 0, 0])) == 0.0
    assert abs(entropy_bits(np.array([1.0, 1, 0, 0])) - 1.0) < 1e-12
    assert entropy_bits(np.zeros(4)) == 0.0


def test_jsd_is_zero_for_equal_and_one_for_disjoint_distributions():
    assert abs(jensen_shannon_bits(np.array([1.0, 2, 3, 4]), np.array([2.0, 4, 6, 8]))) < 1e-12
    assert abs(jensen_shannon_bits(np.array([3.0, 3, 0, 0]), np.array([0.0, 0, 1, 5])) - 1.0) < 1e-12
    p, q = np.array([0.5, 0.5, 0, 0]), np.array([0.5, 0, 0.5, 0])  # half the mass shared: JSD = 0.5 bit
    assert abs(jensen_shannon_bits(p, q) - 0.5) < 1e-12
    assert np.isnan(jensen_shannon_bits(np.zeros(4), q))


def test_mode_report_counts_and_skips_missing_modes():
    rep = mode_report(["1-1", "1-1", "2-2", None, "1-2"], LABELS)
    assert rep["counts"] == [2, 1, 0, 1] and rep["no_mode"] == 1
    assert rep["freq"] == [0.5, 0.25, 0.0, 0.25] and rep["max_entropy_bits"] == 2.0
    assert abs(rep["entropy_bits"] - 1.5) < 1e-12
    assert mode_counts([None], LABELS).sum() == 0


def test_bootstrap_and_permutation_separate_same_from_collapsed_modes():
    rng = np.random.default_rng(0)
    uniform_a = list(rng.choice(LABELS, 200))
    uniform_b = list(rng.choice(LABELS, 200))
    collapsed = ["1-1"] * 150 + list(rng.choice(LABELS, 50))
    jsd_same, (lo, hi) = bootstrap_jsd(uniform_a, uniform_b, LABELS, draws=500)
    assert lo <= jsd_same <= hi and hi < 0.05
    assert permutation_p(uniform_a, uniform_b, LABELS, draws=500) > 0.05
    jsd_diff, (lo2, _) = bootstrap_jsd(uniform_a, collapsed, LABELS, draws=500)
    assert jsd_diff > 0.2 and lo2 > hi
    assert permutation_p(uniform_a, collapsed, LABELS, draws=500) < 0.01


def test_blockpush_score_p1_p2_and_mode_from_entries():
    assert unique_reward_sum([0.0, 0.0, 0.49, 0.0, 0.51]) == 1.0
    out = blockpush_outcome([0.0, 0.49, 0.0, 0.51], {"entries": [(1, 0), (0, 1)]})
    assert out == {"p1": True, "p2": True, "mode": "2-1", "entries": [(1, 0), (0, 1)]}
    one = blockpush_outcome([0.0, 0.49, 0.0], {"entries": [(0, 1)]})
    assert one["p1"] and not one["p2"] and one["mode"] == "1-2"
    same_step = blockpush_outcome([0.0, 0.51], {"entries": [(0, 0), (1, 1)]})  # both in one step: 0.51, not p2
    assert same_step["p1"] and not same_step["p2"]
    assert blockpush_outcome([0.0, 0.0], {"entries": []})["mode"] is None
