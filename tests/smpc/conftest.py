"""Fixtures of the smpc tests: PINN-PCE-like fields from exact/reference solutions at the nodes."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pdes import get_case, output_grid
from pinnpce.solvers.spectral1d import SpectralSolver1D


def exact_fields(name: str, nx: int, nt: int | None = None, order: int | None = None) -> dict:
    """pce_fields datasets with node_fields from the closed form (NS) or the spectral solver."""
    case = get_case(name)
    spec = {"nx": nx, "ny": nx}
    if nt is not None:
        spec["nt"] = nt
    grid = output_grid(case, spec)
    order = order if order is not None else {"burgers": 3, "kdv": 2, "ns": 3}[name]
    rule = pce.gauss_rule(["legendre"], n=5)
    basis = pce.total_degree(["legendre"], order=order)
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    if name == "ns":
        xx, yy = np.meshgrid(grid["x"], grid["y"], indexing="ij")
        amp = np.exp(-2 * nu[:, None] * grid["t"][None])
        u = -amp[:, :, None, None] * np.sin(yy) * np.cos(xx)
        v = amp[:, :, None, None] * np.sin(xx) * np.cos(yy)
        node_fields = np.stack([u, v, 0 * u], axis=1)
    else:
        x = grid["x"]
        u0 = np.array([case.initial_condition(x, nu=n)["u"] for n in nu])
        node_fields = SpectralSolver1D(case, nx, 0.005).solve(u0, nu, grid["t"])[:, None]
    return {**grid, "nodes": rule.nodes, "weights": rule.weights,
            "multi_indices": basis.multi_indices, "node_fields": node_fields}


@pytest.fixture(scope="session")
def ns_fields() -> dict:
    return exact_fields("ns", 8)


@pytest.fixture(scope="session")
def burgers_fields() -> dict:
    return exact_fields("burgers", 32)


@pytest.fixture(scope="session")
def kdv_fields() -> dict:
    return exact_fields("kdv", 64)


@pytest.fixture(scope="session")
def allen_cahn_fields() -> dict:
    return exact_fields("allen_cahn", 32, order=3)
