"""Frozen settings of the analysis stages, built from their validated config sections.

:class:`DecaySettings` is the ``<case>.decay`` section and :class:`ValidationSettings` the
``<case>.validate`` section; keys, meanings and defaults are those of
``workflow/schemas/sections/{decay,validate}.schema.yaml`` (the one place the defaults
are written; a stage fills them with :func:`pinnpce.config.fill_section` first).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

from pinnpce.config.settings import SectionSettings

__all__ = ["DecaySettings", "ValidationSettings"]


@dataclass(frozen=True)
class DecaySettings(SectionSettings):
    """``<case>.decay``: the refined Gauss rule and the decay fits (decay.schema.yaml).

    Attributes:
        n_nodes: N_s of the refined rule; max_degree: highest |α| of the norms;
        fit_min_degree: first degree of the fits; noise_floor_factor: PINN/reference
        norm ratio that marks the noise floor; components: components of the norm
        (None = all).
    """

    SECTION: ClassVar[str] = "decay"

    n_nodes: int
    max_degree: int
    fit_min_degree: int
    noise_floor_factor: float
    components: tuple[str, ...] | None



@dataclass(frozen=True)
class ValidationSettings(SectionSettings):
    """``<case>.validate``: Monte Carlo comparison and error budget (validate.schema.yaml).

    Attributes:
        mc_samples, mc_seeds: PINN Monte Carlo samples per run and runs;
        reference_mc_samples, reference_mc_seeds: the same for the reference solver
            (None = the PINN's);
        mc_chunk: samples per vectorised call; mc_evaluation: ``"interpolant"`` (each
            model through its verified Chebyshev interpolant in ξ) or ``"direct"``;
            mc_interpolation_max_points: the most tensor nodes of an interpolant for M > 1;
            mc_stride: ``{"t", "x"[, "y"]}`` strides of the Monte Carlo grid; times: report
            times (None = max over time only);
        components, mc_components: components of the error norms and of the Monte
            Carlo comparison (None = all, resp. all but the pressure);
        std_floor: relative std norm below which a time is skipped;
        fine_nodes, max_degree, fit_min_degree, quadrature_sweep: the error budget's
            fine rule, degrees, fit start and quadrature refinement.
    """

    SECTION: ClassVar[str] = "validate"

    mc_samples: int
    mc_seeds: int
    reference_mc_samples: int | None
    reference_mc_seeds: int | None
    mc_chunk: int
    mc_evaluation: str
    mc_interpolation_max_points: int
    mc_stride: Mapping[str, int]
    times: tuple[float, ...] | None
    components: tuple[str, ...] | None
    mc_components: tuple[str, ...] | None
    std_floor: float
    fine_nodes: int
    max_degree: int
    fit_min_degree: int
    quadrature_sweep: tuple[int, ...]
