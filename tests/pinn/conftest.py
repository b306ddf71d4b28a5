"""Shared fixtures of the pinn tests: one torch thread (the CI machine has 2 shared cores)."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def assert_taylor_matches_autograd():
    """Check that Taylor-mode and nested-autograd derivatives of ``model`` agree at ``points``
    for every derivative the case needs: max |a − b| <= 1e-12 · max(max |b|, ``floor``)
    (float64 models). Returns the Taylor derivatives for further checks."""
    from pinnpce.pinn.derivatives import autograd_derivatives, taylor_derivatives

    def check(model, case, points, floor=1.0):  # noqa: ANN001, ANN202
        names = case.derivatives_needed
        fast = taylor_derivatives(model, points, names, case.components, case.space_names)
        ref = autograd_derivatives(model, points, names, case.components, case.space_names)
        assert set(fast) == set(names)
        for name in names:
            a, b = fast[name].detach(), ref[name].detach()
            assert a.shape == b.shape == (points.shape[0],), name
            err = float((a - b).abs().max())
            assert err <= 1e-12 * max(float(b.abs().max()), floor), (name, err)
        return fast

    return check
