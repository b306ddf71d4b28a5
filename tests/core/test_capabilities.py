"""Capabilities declared on the case (issue 13 item 1): who implements what, and the error a
case gets where it lacks what a solver or the SMPC needs (naming the case and the members)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from pinnpce.config import fill_section
from pinnpce.pdes import base, get_case, output_grid
from pinnpce.pdes.base import CapabilityError, UncertainParameter, require
from pinnpce.smpc.experiments.builders import node_states
from pinnpce.solvers import (
    SpectralNS2D,
    SpectralSolver1D,
    UpwindImplicitBurgers,
    reference_solution,
)

#: the table of docs/INTERFACES.md ("pinnpce.pdes"): capability -> cases implementing it
IMPLEMENTED = {
    base.ClosedForm: {"burgers", "ns"},
    base.SpectralModel: {"burgers", "kdv"},
    base.GalileanShift: {"burgers", "kdv"},
    base.ActuatorShapes: {"burgers", "kdv"},
    base.AmplitudeMode: {"ns"},
    base.ForcedNavierStokes2D: {"ns"},
    base.UpwindBurgersForm: {"burgers"},
    base.ConservedQuantity: {"kdv"},
    base.ParameterLowerBound: {"burgers", "kdv", "ns"},
    base.ReferenceResolution: {"burgers", "kdv", "ns"},
}


@pytest.mark.parametrize("capability", list(IMPLEMENTED), ids=lambda c: c.__name__)
def test_each_case_declares_exactly_its_capabilities(capability: type) -> None:
    have = {name for name in ("burgers", "kdv", "ns") if isinstance(get_case(name), capability)}
    assert have == IMPLEMENTED[capability]


def test_spectral_model_and_galilean_speed_agree() -> None:
    for name in ("burgers", "kdv"):
        case = get_case(name)
        assert case.flux_coefficient == case.galilean_speed


@dataclass(frozen=True)
class _Bare1D:
    """A 1D case with the PDECase members only (a name no real case would take)."""

    name: str = "bare_case_for_tests"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    lengths: tuple[float, ...] = (1.0,)
    T: float = 1.0
    parameter: UncertainParameter = UncertainParameter("nu", 0.5, 1.5)
    derivatives_needed: tuple[str, ...] = ("u", "u_t")
    default_grid: dict = field(default_factory=lambda: {"nx": 16, "nt": 5})

    def initial_condition(self, *coords: np.ndarray, nu: object = None) -> dict:
        return {"u": np.sin(2 * np.pi * coords[0])}

    def residual(self, d: dict, nu: object, forcing: object = 0.0) -> tuple:
        return (d["u_t"] - forcing,)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        return 0.0 * t * coords[0]


def test_a_missing_capability_names_the_case_and_what_to_provide() -> None:
    bare = _Bare1D()
    assert isinstance(bare, base.PDECase)
    with pytest.raises(CapabilityError, match=r"case 'bare_case_for_tests' has no SpectralModel "
                                              r"\(needed by the Fourier.*linear_symbol, "
                                              r"nonlinear_multiplier, nonlinearity"):
        SpectralSolver1D(bare, 16, 0.01)
    with pytest.raises(CapabilityError, match="has no UpwindBurgersForm.*viscosity"):
        UpwindImplicitBurgers(bare, 16, 0.01)
    grid = output_grid(bare)
    with pytest.raises(CapabilityError, match=r"has no ClosedForm \(needed by "
                                              r"bare_case_for_tests.reference.method"):
        reference_solution(bare, [1.0], grid, fill_section("reference", {"method": "closed_form"}))
    with pytest.raises(CapabilityError, match="has no ReferenceResolution.*reference_resolution"):
        reference_solution(bare, [1.0], grid, fill_section("reference", {}))
    with pytest.raises(CapabilityError, match="neither an AmplitudeMode nor ActuatorShapes"):
        node_states(bare, {"node_fields": np.zeros((2, 1, 5, 16)), "x": grid["x"]})
    with pytest.raises(CapabilityError, match="has no GalileanShift.*galilean_speed"):
        require(bare, base.GalileanShift, "the shift map")


def test_the_2d_solver_asks_for_the_navier_stokes_form() -> None:
    @dataclass(frozen=True)
    class _Bare2D(_Bare1D):
        space_names: tuple[str, ...] = ("x", "y")
        lengths: tuple[float, ...] = (1.0, 1.0)

    with pytest.raises(CapabilityError, match="has no ForcedNavierStokes2D.*forcing_shape"):
        SpectralNS2D(_Bare2D(), 8, 0.01)
