"""The decision rule of a cell and the paired statistics under it, on synthetic ratios whose truth is known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from elbowsat.benchmark.decision import ALPHA, decide, holm_adjusted
from elbowsat.benchmark.stats import compare_paired, iqm_ci, paired_ratio_interval, smallest_p
from elbowsat.exceptions import BenchmarkError


def _ratios(n: int, seed: int = 3) -> np.ndarray:
    """Per-task ratios of a controller to the reference: log-normal around 5, as the benchmark's are."""
    return np.exp(np.random.default_rng(seed).normal(math.log(5.0), 1.0, n))


def test_equal_controllers_are_level() -> None:
    a = _ratios(16)
    decision = decide({"a": a, "b": a.copy()}, seed=0)
    assert decision is not None
    assert decision.winner is None and decision.level == ("a", "b")
    (step,) = decision.steps
    assert step.ratio == 1.0 and step.p_value is None and not step.shown_worse


def test_a_constant_gap_of_one_and_a_half_on_16_tasks_names_the_winner() -> None:
    a = _ratios(16)
    decision = decide({"slow": 1.5 * a, "fast": a}, seed=0)
    assert decision is not None
    assert decision.best == "fast" and decision.winner == "fast" and decision.level == ("fast",)
    (step,) = decision.steps
    assert step.against == "slow" and step.ratio == pytest.approx(1 / 1.5)
    assert step.p_value is not None and step.p_value <= ALPHA
    assert step.high is not None and step.high < 1.0


def test_a_gap_buried_in_noise_is_level() -> None:
    """A true gap of 1.2× under a task-to-task spread of e^±1: 16 tasks cannot show it."""
    a = _ratios(16)
    noisy = 1.2 * a * np.exp(np.random.default_rng(8).normal(0.0, 1.0, 16))
    decision = decide({"a": a, "noisy": noisy}, seed=0)
    assert decision is not None
    assert decision.winner is None and set(decision.level) == {"a", "noisy"}
    (step,) = decision.steps
    assert step.p_value is not None and step.p_value > ALPHA
    assert step.low is not None and step.high is not None and step.low < 1.0 < step.high


def test_too_few_tasks_name_no_winner_however_large_the_gap() -> None:
    """On 4 tasks the exact test cannot go below 2/2⁴ = 0.125, though every resample shows the gap."""
    a = _ratios(4)
    decision = decide({"a": a, "b": 3.0 * a * np.linspace(1.0, 1.3, 4)}, seed=0)
    assert decision is not None and decision.winner is None
    (step,) = decision.steps
    assert step.p_value == pytest.approx(smallest_p(4)) and step.high is not None and step.high < 1.0


def test_holm_accounts_for_the_other_comparisons() -> None:
    """6 tasks of one sign give p = 2/2⁶ ≈ 0.031: a winner against one controller, level against two."""
    a = _ratios(6)
    b = a * np.linspace(1.5, 2.0, 6)
    c = a * np.linspace(1.6, 2.2, 6)
    one = decide({"a": a, "b": b}, seed=0)
    assert one is not None and one.winner == "a"
    assert one.steps[0].p_value == pytest.approx(2 / 2**6)
    two = decide({"a": a, "b": b, "c": c}, seed=0)
    assert two is not None and two.winner is None and two.level == ("a", "b", "c")
    assert [step.level for step in two.steps] == pytest.approx([ALPHA / 2, ALPHA])
    assert not any(step.shown_worse for step in two.steps)  # the first step fails: the steps stop there


def test_level_keeps_only_those_not_shown_worse() -> None:
    a = _ratios(16)
    decision = decide(
        {"a": a, "worse": 2.0 * a, "noisy": 1.1 * a * np.exp(np.random.default_rng(9).normal(0.0, 1.0, 16))}, seed=0
    )
    assert decision is not None and decision.winner is None
    assert decision.level == ("a", "noisy")
    assert [(s.against, s.shown_worse) for s in decision.steps] == [("worse", True), ("noisy", False)]


def test_holm_adjusted_p_values() -> None:
    assert holm_adjusted([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm_adjusted([0.5, 0.001]) == pytest.approx([0.5, 0.002])
    assert holm_adjusted([0.9, 0.8, 0.7]) == pytest.approx([1.0, 1.0, 1.0])


def test_the_decision_is_reproducible_and_checks_its_input() -> None:
    a = _ratios(10)
    ratios = {"a": a, "b": a * np.exp(np.random.default_rng(4).normal(0.3, 0.5, 10))}
    assert decide(ratios, seed=5) == decide(ratios, seed=5)
    assert decide({}, seed=0) is None
    with pytest.raises(BenchmarkError, match="same tasks"):
        decide({"a": a, "b": a[:5]}, seed=0)
    with pytest.raises(BenchmarkError, match="finite and positive"):
        decide({"a": a, "b": -a}, seed=0)
    with pytest.raises(BenchmarkError, match="alpha"):
        decide(ratios, seed=0, alpha=1.5)


def test_paired_comparisons_are_antisymmetric() -> None:
    a, b = _ratios(12, 1), _ratios(12, 2)
    ab, ba = compare_paired(a, b, seed=0), compare_paired(b, a, seed=0)
    assert ab.ratio == pytest.approx(1 / ba.ratio) and ab.p_value == pytest.approx(ba.p_value)
    assert ab.ratio_low == pytest.approx(1 / ba.ratio_high) and ab.ratio_high == pytest.approx(1 / ba.ratio_low)
    assert ab.improvement == pytest.approx(1 - ba.improvement)
    assert ab.ratio == pytest.approx(stats.gmean(a) / stats.gmean(b))
    assert ab.ratio_low is not None and ab.ratio_high is not None and ab.ratio_low < ab.ratio < ab.ratio_high
    interval = paired_ratio_interval(a, b, seed=0, confidence=0.99)
    assert interval is not None and interval[0] <= ab.ratio_low and interval[1] >= ab.ratio_high  # wider


def test_iqm_and_the_smallest_p() -> None:
    x = _ratios(20)
    iqm = iqm_ci(x, seed=0)
    assert iqm.value == pytest.approx(stats.trim_mean(x, 0.25)) and iqm.n == 20
    assert iqm.low is not None and iqm.high is not None and iqm.low < iqm.value < iqm.high
    assert iqm_ci([2.0, 2.0, 2.0]) == iqm_ci([2.0, 2.0, 2.0], seed=9)  # a point: no resampling
    assert smallest_p(8) == 2 / 256 and smallest_p(1) == 1.0 and smallest_p(0) == 1.0
    # the exact test reaches its floor where every difference has one sign
    assert stats.wilcoxon(-np.arange(1.0, 9.0)).pvalue == pytest.approx(smallest_p(8))
