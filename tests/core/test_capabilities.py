"""Capabilities declared on the case: who implements what, and the error a
case gets where it lacks what a solver or the SMPC needs (naming the case and the members)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pytest

from pinnpce.config import fill_section
from pinnpce.pdes import CASES, base, get_case, output_grid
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
    base.MultiParameterCase: {"burgers", "ns"},
}


@pytest.mark.parametrize("capability", list(IMPLEMENTED), ids=lambda c: c.__name__)
def test_each_case_declares_exactly_its_capabilities(capability: type) -> None:
    have = {name for name in ("burgers", "kdv", "ns") if isinstance(get_case(name), capability)}
    assert have == IMPLEMENTED[capability]


#: Every capability Protocol of pinnpce.pdes.base (PDECase is what every case provides).
CAPABILITIES = [obj for obj in vars(base).values()
                if isinstance(obj, type) and getattr(obj, "_is_runtime_protocol", False)
                and obj is not base.PDECase]


def _members(capability: type) -> set[str]:
    names: set[str] = set()
    for klass in capability.__mro__:
        if getattr(klass, "_is_protocol", False) and klass is not Protocol:
            names |= {n for n in vars(klass) if not n.startswith("_")}
            names |= set(getattr(klass, "__annotations__", {}))
    return names


def test_the_capability_list_is_the_documented_one() -> None:
    assert set(CAPABILITIES) == set(IMPLEMENTED)


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_case_provides_each_capability_it_starts_whole(name: str) -> None:
    """A case with some members of a capability has all of them (a partial one would be
    skipped by the isinstance checks the package makes, silently)."""
    case = get_case(name)
    for capability in CAPABILITIES:
        members = _members(capability)
        present = {m for m in members if hasattr(case, m)}
        assert not present or present == members, (
            f"{name} has {sorted(present)} of {capability.__name__} but lacks "
            f"{sorted(members - present)}")
        assert bool(present) == isinstance(case, capability), capability.__name__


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


def test_the_shift_map_without_a_galilean_shift_names_the_discretized_map() -> None:
    """Allen-Cahn (actuator shapes, no GalileanShift) with the uniform input on the shift map:
    the error names the capability and the alternative, smpc.map: discretized."""
    from pinnpce.smpc.experiments.builders import build_setup

    case = get_case("allen_cahn")
    grid = output_grid(case, {"nt": 5, "nx": 16})
    nodes = np.array([[-0.5], [0.5]])
    fields = np.zeros((2, 1, grid["t"].size, grid["x"].size))
    datasets = {"t": grid["t"], "x": grid["x"], "nodes": nodes, "weights": np.array([0.5, 0.5]),
                "multi_indices": np.array([[0], [1]]), "node_fields": fields}
    smpc = fill_section("smpc", {"horizon": 2, "input_weight": 0.01, "map": "surrogate",
                                 "chance": {"enabled": False}})
    with pytest.raises(CapabilityError, match=r"case 'allen_cahn' has no GalileanShift "
                                              r"\(needed by smpc.map: surrogate.*the "
                                              r"alternative without it: smpc.map: discretized"):
        build_setup(case, datasets, smpc)
