"""The pointwise relative tracking error reads only the points where the reference is not small."""

from __future__ import annotations

import numpy as np

from pinnpce.smpc.experiments.metrics import POINTWISE_REFERENCE_FLOOR, pointwise_relative_max


def test_pointwise_error_leaves_out_the_zero_crossings_of_the_reference() -> None:
    """u_ref = sin(πx/2) crosses zero at x = 0, 2; a mean offset by 0.01 also crosses zero
    next to them, where |(ū − u_ref)/ū| over every x exceeds 1 (100 %). On the points with
    |u_ref| >= 0.1 max|u_ref| the value is the closed form 0.01 / (0.1 - 0.01) at most."""
    x = np.linspace(0.0, 4.0, 400, endpoint=False)
    reference = np.sin(np.pi * x / 2)
    mean = reference + 0.01
    with np.errstate(divide="ignore", invalid="ignore"):
        everywhere = float(np.nanmax(np.abs((mean - reference) / mean)))
    assert everywhere > 1.0
    kept = np.abs(reference) >= POINTWISE_REFERENCE_FLOOR * np.abs(reference).max()
    expected = float(np.max(np.abs((mean[kept] - reference[kept]) / mean[kept])))
    assert pointwise_relative_max(mean, reference) == expected
    assert expected <= 0.01 / (POINTWISE_REFERENCE_FLOOR - 0.01)
    assert pointwise_relative_max(mean, reference, floor=0.0) == everywhere


def test_pointwise_error_without_a_point_to_read_is_nan() -> None:
    assert np.isnan(pointwise_relative_max(np.ones(8), np.zeros(8)))
    assert pointwise_relative_max(np.full(4, 2.0), np.full(4, 1.0)) == 0.5
