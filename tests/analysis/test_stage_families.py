"""The per-case stages with the Jacobi, Laguerre and log-normal parameter families.

Burgers' closed-form reference makes this cheap: a 10-step PINN, the reference,
project, decay and validate stages run with each family, and what the artifacts hold
is checked against the family's Gauss rule and ν map.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.io import read_artifact
from pinnpce.pdes import get_case
from pinnpce.stages import decay, project, reference, train, validate

FAMILIES = {
    "jacobi": {"jacobi_alpha": 1.0, "jacobi_beta": 0.5},
    "laguerre": {"laguerre_shape": 3.0},
    "lognormal": {},
}
#: The Cole–Hopf initial condition is singular for ν >= ln 2/(5π²) = 0.0140: the unbounded
#: families get ranges whose ξ tails (probability 1e-12, where the PINN's hard initial
#: condition is fitted) stay below it.
RANGES = {"jacobi": [0.008, 0.012], "laguerre": [0.0099, 0.0101], "lognormal": [0.0098, 0.0102]}
GRID = {"nx": 32, "nt": 21}
TINY_PINN = {"hidden": [12, 12], "fourier_modes": 2, "n_interior": 60, "n_ic": 16, "n_bc": 8,
             "batch_interior": 64, "batch_ic": 16, "batch_bc": 8, "steps": 4, "log_every": 2,
             "val_every": 1000, "val_nx": 8, "val_nt": 5, "checkpoint_every": 1000}
VALIDATE = {"mc_samples": 200, "mc_seeds": 2, "reference_mc_samples": 20,
            "reference_mc_seeds": 2, "mc_chunk": 100, "mc_stride": {"t": 5, "x": 4},
            "times": [1.0], "quadrature_sweep": [2, 3, 4], "fine_nodes": 10, "max_degree": 8}


@pytest.fixture(scope="module", params=list(FAMILIES))
def pipeline(request, tmp_path_factory):
    family = request.param
    root: Path = tmp_path_factory.mktemp(family)
    pde = {"nu_range": RANGES[family], "family": family, **FAMILIES[family]}
    quadrature = {"family": family, "n_nodes": 4}
    pce_params = {"order": 3, **quadrature}
    files = {name: root / name for name in ("model.pt", "log.h5", "fields.h5", "reference.h5",
                                            "decay.h5", "validation.h5")}
    train.run("burgers", {"pde": pde, "pinn": TINY_PINN, "quadrature": quadrature, "seed": 0,
                          "device": "cpu"}, {},
              {"model": files["model.pt"], "log_h5": files["log.h5"],
               "metrics": root / "train.json"})
    reference.run("burgers", {"pde": pde, "quadrature": quadrature, "grid": GRID,
                              "reference": {"method": "closed_form"}}, {},
                  {"fields": files["reference.h5"], "metrics": root / "reference.json"})
    project.run("burgers", {"pde": pde, "pce": pce_params, "grid": GRID},
                {"model": files["model.pt"]},
                {"fields": files["fields.h5"], "metrics": root / "project.json"})
    decay_metrics = decay.run("burgers", {"pde": pde, "decay": {"n_nodes": 10, "max_degree": 8},
                                          "grid": GRID, "reference": {"method": "closed_form"}},
                              {"model": files["model.pt"]},
                              {"decay": files["decay.h5"], "metrics": root / "decay.json"})
    validate_metrics = validate.run(
        "burgers", {"pde": pde, "pce": pce_params, "grid": GRID, "validate": VALIDATE,
                    "seed": 0},
        {"model": files["model.pt"], "fields": files["fields.h5"],
         "reference": files["reference.h5"]},
        {"validation": files["validation.h5"], "metrics": root / "validate.json"})
    return {"family": family, "pde": pde, "files": files, "decay": decay_metrics,
            "validate": validate_metrics}


def test_artifacts_sit_at_the_family_gauss_nodes(pipeline) -> None:
    parameter = get_case("burgers", **pipeline["pde"]).parameter
    rule = pce.gauss_rule([parameter.pce_family], n=4)
    for name, kind in (("reference.h5", "reference_fields"), ("fields.h5", "pce_fields")):
        art = read_artifact(pipeline["files"][name], kind)
        np.testing.assert_array_equal(art["nodes"], rule.nodes)
        np.testing.assert_array_equal(art["weights"], rule.weights)
        assert list(art.attrs["families"]) == [parameter.pce_family]
    fields = pce.PolynomialChaos(read_artifact(pipeline["files"]["fields.h5"],
                                               "pce_fields")["coefficients"],
                                 pce.total_degree([parameter.pce_family], 3))
    assert fields.coefficients.shape[0] == 4


def test_reference_moments_are_the_family_quadrature_of_the_closed_form(pipeline) -> None:
    """mean/std of the reference artifact = Σ ω_j u(ν(ξ_j)) with the family's nodes and map."""
    from pinnpce.pdes import output_grid
    from pinnpce.pdes.burgers import cole_hopf_solution

    case = get_case("burgers", **pipeline["pde"])
    rule = pce.gauss_rule([case.parameter.pce_family], n=4)
    grid = output_grid(case, GRID)
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    u = cole_hopf_solution(grid["x"][None, None, :], grid["t"][None, :, None],
                           nu[:, None, None])                     # (N_s, nt, nx)
    art = read_artifact(pipeline["files"]["reference.h5"], "reference_fields")
    np.testing.assert_allclose(art["mean"][0], np.tensordot(rule.weights, u, axes=1),
                               rtol=1e-12, atol=1e-14)


def test_validation_and_decay_run_with_finite_metrics(pipeline) -> None:
    metrics = pipeline["decay"] | pipeline["validate"]
    for key in ("burgers.mc.mean_rel", "burgers.pce.mean_rel_l2_max", "burgers.decay.r_fit"):
        assert np.isfinite(metrics[key]), key


# -- the other places that draw ξ ----------------------------------------------------------

def test_monte_carlo_draws_the_family_sampler_and_is_unchanged_for_the_paper() -> None:
    from pinnpce.analysis.mc_validation import run_monte_carlo
    from pinnpce.solvers import monte_carlo_moments

    def field(xi):
        return np.stack([xi[:, 0], xi[:, 0] ** 2], axis=1)

    for family in ("legendre", "hermite"):  # the sampler path draws what the name path drew
        by_name = monte_carlo_moments(field, 500, seed=3, chunk=128, family=family)
        by_sampler = monte_carlo_moments(field, 500, seed=3, chunk=128,
                                         family=pce.get_family(family).sampler)
        np.testing.assert_array_equal(by_name.mean, by_sampler.mean)
        np.testing.assert_array_equal(by_name.var, by_sampler.var)
    family = "laguerre(shape=3.0)"
    runs = run_monte_carlo(field, 40_000, [1, 2], 10_000, family)
    np.testing.assert_allclose(runs.means[:, 0], 3.0, rtol=0.02)     # E ξ = k
    np.testing.assert_allclose(runs.means[:, 1], 12.0, rtol=0.03)    # E ξ² = k + k²
    from pinnpce.analysis import AnalysisError
    with pytest.raises(AnalysisError, match=r"validate: family: 'laguerre' needs its shape"):
        run_monte_carlo(field, 10, [1], 5, "laguerre")


def test_smpc_true_parameter_draws() -> None:
    from pinnpce.smpc.experiments.plant_batch import true_parameter_batch

    for family, draw in (("legendre", lambda rng: rng.uniform(-1.0, 1.0, 50)),
                         ("hermite", lambda rng: rng.standard_normal(50))):
        xi, nu = true_parameter_batch(get_case("kdv", family=family), 50, seed=5)
        np.testing.assert_array_equal(xi, draw(np.random.default_rng(5)))  # as before
    case = get_case("kdv", family="jacobi", jacobi_alpha=2.0, jacobi_beta=0.5)
    xi, nu = true_parameter_batch(case, 20_000, seed=5)
    assert abs(xi.mean() - (0.5 - 2.0) / 4.5) < 0.01          # E ξ = (β - α)/(α + β + 2)
    assert nu.min() >= 0.8 and nu.max() <= 1.2
    np.testing.assert_allclose(nu, case.parameter.from_standard(xi))
