"""The batched Gauss rules of the M = 2 posterior's conditional lines
(:func:`pinnpce.smpc.estimation.xi_posterior_nd._line_gauss_rules`) are, row by row, the
Stieltjes + Golub–Welsch rule of each line's discrete measure (pce.stieltjes_recurrence,
pce.gauss_rule_1d), and exact for polynomials of degree 2n − 1 on it."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.smpc.estimation.xi_posterior import PosteriorFailure
from pinnpce.smpc.estimation.xi_posterior_nd import _line_gauss_rules


def lines_and_weights() -> tuple[np.ndarray, np.ndarray]:
    """(5, 64) GL lines over shifted intervals and narrow Gaussian-like weights on them (one
    row scaled by 1e-200: each row is normalised on its own)."""
    t, w = pce.gauss_rule_1d("legendre", 64)
    lines = np.stack([0.3 * k - 0.5 + 0.2 * (t + 1.0) for k in range(5)])
    centre = lines.mean(axis=1, keepdims=True) + 0.03
    weights = np.exp(-(((lines - centre) / 0.05) ** 2)) * w
    weights[2] *= 1e-200
    return lines, weights


def test_rows_are_each_lines_gauss_rule() -> None:
    lines, weights = lines_and_weights()
    nodes, rule_weights = _line_gauss_rules(lines, weights, 5)
    assert nodes.shape == rule_weights.shape == (5, 5)
    for row in range(5):
        a, b = pce.stieltjes_recurrence(lines[row], weights[row], 6)
        family = pce.family_from_recurrence(a, b, "line", "line", (lines[row, 0],
                                            lines[row, -1]), lambda rng, shape: None)
        ref_nodes, ref_weights = pce.gauss_rule_1d(family, 5)
        np.testing.assert_allclose(nodes[row], ref_nodes, rtol=0, atol=1e-14)
        np.testing.assert_allclose(rule_weights[row], ref_weights, rtol=0, atol=1e-14)
        # exact to degree 2n - 1 = 9 against the discrete measure itself
        measure = weights[row] / weights[row].sum()
        for degree in range(10):
            assert rule_weights[row] @ nodes[row] ** degree == pytest.approx(
                measure @ lines[row] ** degree, rel=1e-11, abs=1e-15)


@pytest.mark.parametrize("row", ["zero", "nan", "mixed sign"])
def test_a_line_without_a_measure_fails(row: str) -> None:
    lines, weights = lines_and_weights()
    if row == "mixed sign":
        weights[1, ::2] *= -1.0
    else:
        weights[1] = 0.0 if row == "zero" else np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        with pytest.raises(PosteriorFailure, match="not a measure"):
            _line_gauss_rules(lines, weights, 5)
