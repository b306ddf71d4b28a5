"""Validation with M = 2 uncertain parameters (pinnpce.analysis.multi_validation): the closed
form's Monte Carlo moments against its tensor-Gauss moments, and the PINN-PCE moments against
Monte Carlo of the same (tiny, briefly trained) PINN; the tensor-interpolant Monte Carlo
(validate.mc_evaluation: interpolant, the default) against the direct one on the same draws,
and the node budget's fallback to direct. A few seconds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pinnpce.analysis.multi_validation import validate_multi_parameter, xi_sampler
from pinnpce.analysis.reference_checks import reference_at_nodes
from pinnpce.analysis.settings import ValidationSettings
from pinnpce.config import fill_section
from pinnpce.pdes import get_case, output_grid
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.surrogate import ParametricSurrogate, project_to_fields
from pinnpce.pinn.training import train
from pinnpce.pinn.xi_rules import quadrature_rule
from pinnpce.solvers import resolve_settings

TINY = {"hidden": [12, 12], "fourier_modes": 3, "ic": "soft", "n_interior": 40, "n_ic": 8,
        "n_bc": 4, "batch_interior": 96, "batch_ic": 32, "steps": 8, "lm_steps": 0,
        "lbfgs_steps": 0, "val_every": 4}


def test_sampler_draws_each_family() -> None:
    rng = np.random.default_rng(0)
    xi = xi_sampler(["legendre", "hermite"])(rng, (4000, 2))
    assert xi.shape == (4000, 2)
    assert np.all(np.abs(xi[:, 0]) <= 1.0) and np.abs(xi[:, 1]).max() > 2.0
    assert abs(np.std(xi[:, 1]) - 1.0) < 0.05 and abs(np.std(xi[:, 0]) - 3**-0.5) < 0.02


@pytest.fixture(scope="module")
def validated(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    torch.set_num_threads(1)
    case = get_case("burgers", a_range=[1.9, 2.5])
    quadrature = {"n_nodes": 6}
    rule = quadrature_rule(case, quadrature)
    result = train(case, pinn_config_from_params(TINY), rule.nodes, seed=0, device="cpu",
                   progress=False)
    surrogate = ParametricSurrogate(result.model, case, {"a_range": [1.9, 2.5]})
    grid = output_grid(case, {"nx": 32, "nt": 11})
    fields = project_to_fields(surrogate, {"order": 5, "family": "legendre", **quadrature},
                               grid, tmp_path_factory.mktemp("m2") / "fields.h5")
    settings = resolve_settings(case, fill_section("reference", {"method": "closed_form"}))
    reference = reference_at_nodes(case, rule, grid, settings)
    runs = {}
    for name, extra in (("interpolant", {}), ("direct", {"mc_evaluation": "direct"}),
                        ("over_budget", {"mc_interpolation_max_points": 80})):
        cfg = ValidationSettings.from_section(fill_section("validate", {
            "mc_samples": 4000, "mc_seeds": 2, "mc_stride": {"t": 5, "x": 4},
            "times": [1, 3, 5], **extra}), "burgers.validate")
        runs[name] = validate_multi_parameter(
            "burgers", surrogate, grid, cfg, seed=0, fields=fields,
            reference={"node_fields": reference.node_fields}, reference_settings=settings)
    return runs["interpolant"], fields, reference, grid, runs


def test_closed_form_monte_carlo_matches_its_gauss_moments(validated) -> None:  # noqa: ANN001
    out, _, reference, grid, _ = validated
    t_index = [int(np.argmin(np.abs(grid["t"] - t))) for t in (1, 3, 5)]
    gauss_mean, gauss_std = reference.mean[:, t_index], reference.std[:, t_index]
    mean_error = np.linalg.norm(out.exact_mean - gauss_mean) / np.linalg.norm(gauss_mean)
    # the Monte Carlo mean is within a few CLT standard errors of the exact (Gauss) mean
    assert mean_error < 4.0 * out.exact_mean_noise
    std_error = np.linalg.norm(out.exact_std - gauss_std) / np.linalg.norm(gauss_std)
    assert std_error < 3.0 / np.sqrt(out.exact_samples)  # measured 0.009 at N = 8000
    assert out.exact_samples == 8000 and out.times.tolist() == [1.0, 3.0, 5.0]


def test_pce_of_the_pinn_matches_its_monte_carlo(validated) -> None:  # noqa: ANN001
    out, fields, _, _, _ = validated
    assert out.nodes.shape == (36, 2) and out.node_rel_l2.shape == (36,)
    assert np.all(out.mc_mean_rel < 4.0 * out.mc_mean_noise + 1e-3)
    assert np.all(out.mc_std_rel < 2.5 / np.sqrt(4000))  # measured 0.011, 0.010
    metrics = out.metrics()
    for t in ("1", "3", "5"):
        assert np.isfinite(metrics[f"burgers.pce.mean_rel_l2_at_t{t}"])
        assert np.isfinite(metrics[f"burgers.pce.std_rel_l2_at_t{t}"])
    assert metrics["burgers.pinn.Ep"] == pytest.approx(float(out.node_abs_l2.max()))
    assert set(out.datasets()) >= {"nodes", "exact_mc_mean", "mc_pinn_mean", "mc_t", "mc_x"}
    assert "M = 2" in out.attrs()["verdict"]


_STATISTICS = ("exact_mean", "exact_std", "mean_rel_t", "std_rel_t", "pinn_means", "pinn_stds",
               "mc_mean_rel", "mc_std_rel")


def test_interpolated_monte_carlo_equals_the_direct_one(validated) -> None:  # noqa: ANN001
    """The same draws through the tensor interpolants and through the models: every Monte
    Carlo statistic to rounding; both interpolants measured and reported."""
    out, direct = validated[0], validated[4]["direct"]
    for name in _STATISTICS:
        np.testing.assert_allclose(getattr(out, name), getattr(direct, name), rtol=1e-10,
                                   atol=1e-13, err_msg=name)
    metrics, direct_metrics = out.metrics(), direct.metrics()
    for label in ("pinn", "reference"):
        g = f"burgers.validate.mc_{label}_"
        assert metrics[g + "interpolated"] == 1.0 and direct_metrics[g + "interpolated"] == 0.0
        assert metrics[g + "interpolation_deviation"] <= 1e-12
        degrees = [metrics[g + f"interpolation_degree_{p}"] for p in ("nu", "a")]
        assert set(degrees) <= {8, 16, 32, 64} and metrics[g + "interpolation_degree"] == max(
            degrees)
        assert metrics[g + "interpolation_points"] == np.prod([d + 1 for d in degrees]) + 64
        assert g + "interpolation_degree" not in direct_metrics
    assert out.attrs()["mc_pinn_evaluation"].startswith("tensor Chebyshev interpolant")


def test_over_the_node_budget_the_models_are_evaluated_directly(validated) -> None:  # noqa: ANN001
    """mc_interpolation_max_points 80 < 9 x 9: no interpolant is built, the statistics are
    the direct ones bitwise and the metrics say so."""
    over, direct = validated[4]["over_budget"], validated[4]["direct"]
    for name in _STATISTICS:
        np.testing.assert_array_equal(getattr(over, name), getattr(direct, name), err_msg=name)
    metrics = over.metrics()
    assert metrics["burgers.validate.mc_pinn_interpolated"] == 0.0
    assert metrics["burgers.validate.mc_reference_interpolated"] == 0.0
    assert over.attrs()["mc_pinn_evaluation"].startswith("direct")
