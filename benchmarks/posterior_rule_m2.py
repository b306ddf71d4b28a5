"""The M = 2 posterior's rule for the controller: joint (whitened) against the marginal tensor rule.

Learns (ν, a) of Burgers M = 2 from point measurements of the closed form (the plant's
uncontrolled field, noise σ_y) through the surrogate's PCE (``fields.h5`` of a
``burgers_m2`` run), then compares, against the posterior's fine grid (the truth of the
posterior measure), what each N_s,1 × N_s,1 rule gives the controller: the covariance and
correlation of ξ, and the mean, std and 95 % PCE quantile (the ``pce`` back-off) of the
surrogate's prediction u(x_s, t) at later times, projected with the rule on the posterior
basis (std and quantile: relative error). Also the CPU time of one update.

    python benchmarks/posterior_rule_m2.py results/runs/burgers_m2/burgers/pce/fields.h5
"""

from __future__ import annotations

import argparse
import time

import h5py
import numpy as np

from pinnpce import pce
from pinnpce.pdes import get_case
from pinnpce.smpc.control.chance_quantile import MultiQuantileRule, pce_quantile, quantile_rule
from pinnpce.smpc.estimation.posterior_maps import posterior_moments
from pinnpce.smpc.estimation.xi_posterior import prior_posterior, update_posterior
from pinnpce.smpc.estimation.xi_posterior_nd import TensorPosteriorSettings, rule_moment_errors
from pinnpce.smpc.prediction.moments import PCEMoments


def _weighted_quantile(values: np.ndarray, weights: np.ndarray, level: float) -> float:
    order = np.argsort(values)
    cdf = np.cumsum(weights[order]) - 0.5 * weights[order]
    return float(np.interp(level, cdf / cdf[-1] * (1 - 1e-15), values[order]))


def _controller(post, kind: str):  # noqa: ANN001, ANN202
    """(moments, quantile rule, nodes in ξ) of the rule the controller would use: the joint
    rule (posterior_moments, quantile_rule of the posterior) or the tensor rule of the
    marginals with the basis of its marginal families in ξ (the same resampled grid points
    for the quantile, in ξ)."""
    if kind == "joint":
        return posterior_moments(post), quantile_rule(post, post.basis), post.rule.nodes
    marginal = post.marginal_rule()
    families = list(marginal.families)
    basis = pce.total_degree(families, post.settings.order)
    moments = PCEMoments(marginal.nodes, marginal.weights, basis.multi_indices, families)
    cumulative = np.cumsum(post.grid_weights)
    picked = np.minimum(np.searchsorted(cumulative, (np.arange(4096) + 0.5) / 4096
                                        * cumulative[-1]), cumulative.size - 1)
    points = post.grid_nodes[picked]
    psi_dev = np.delete(basis.evaluate(points), basis.zero_index, axis=1)
    rule = MultiQuantileRule(post, basis, points, psi_dev, np.zeros((psi_dev.shape[1], 0)))
    return moments, rule, marginal.nodes


def _prediction_errors(post, kind: str, coefficients, basis) -> dict[str, float]:  # noqa: ANN001
    """The controller's mean, std and 95 % PCE quantile of u = Σ c_α ψ_α(ξ) (the surrogate in
    the prior basis ``basis``), from the rule's projection, against the fine grid (max over
    outputs)."""
    moments, rule, nodes = _controller(post, kind)
    z = (basis.evaluate(nodes) @ coefficients)[None]                         # (1, N_s, n)
    mean_r, dev = moments.mean(z)[0], moments.deviations(z)[0]             # (n,), (N_P-1, n)
    std_r = np.sqrt(np.sum(dev**2, axis=0))
    q_r, _ = pce_quantile(dev.T, 0.05, rule)
    truth = basis.evaluate(post.grid_nodes) @ coefficients                 # (G, n)
    g = post.grid_weights
    mean_t = g @ truth
    std_t = np.sqrt(g @ (truth - mean_t) ** 2)
    q_t = np.array([_weighted_quantile(truth[:, j], g, 0.95) for j in range(truth.shape[1])])
    return {"mean": float(np.max(np.abs(mean_r - mean_t) / std_t)),
            "std": float(np.max(np.abs(std_r - std_t) / std_t)),
            "q95": float(np.max(np.abs(q_r - (q_t - mean_t)) / np.abs(q_t - mean_t)))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fields", help="pce_fields artifact of a burgers_m2 run")
    parser.add_argument("--noise", type=float, default=0.003, help="σ_y of the sensors")
    parser.add_argument("--truth", type=float, nargs=2, default=(0.6, -0.7), help="ξ_true")
    parser.add_argument("--updates", type=int, default=13, help="measurements (t = 0.02, 0.06..)")
    args = parser.parse_args()
    with h5py.File(args.fields, "r") as f:
        coef = np.asarray(f["coefficients"])[:, 0]                           # (N_P, nt, nx)
        indices, t, x = (np.asarray(f[k]) for k in ("multi_indices", "t", "x"))
        n_nodes = int(round(np.asarray(f["nodes"]).shape[0] ** 0.5))
    case = get_case("burgers", nu_range=(0.008, 0.012), a_range=(1.9, 2.5))
    sensors = np.searchsorted(x, [0.5, 1.5, 2.5, 3.5])
    settings = TensorPosteriorSettings(noise_std=args.noise, priors=("legendre", "legendre"),
                                       n_nodes=n_nodes, order=int(indices.sum(axis=1).max()),
                                       model_indices=indices)
    xi_true = np.asarray(args.truth)
    nu = case.parameter.from_standard(xi_true[0])
    a = 1.9 + 0.6 * 0.5 * (xi_true[1] + 1.0)
    rng = np.random.default_rng(0)
    post, cpu = prior_posterior(settings), []
    for k in range(1, 2 * args.updates, 2):                                  # t = 0.02, 0.06..
        y = case.exact_solution(x[sensors], t[k], nu, a) + args.noise * rng.standard_normal(4)
        start = time.process_time()
        post = update_posterior(post, y, coef[:, k, sensors])
        cpu.append(time.process_time() - start)
    basis = pce.Basis.from_multi_indices(["legendre", "legendre"], indices)
    print(f"posterior after {post.n_updates} updates: mean {post.mean}, std {post.std}, "
          f"correlation {post.correlation:.3f}, ESS {post.ess:.0f}, rule {post.rule_kind}, "
          f"true xi {xi_true}; CPU per update median {1e3 * np.median(cpu):.2f} ms")
    later = coef[:, [50, 150, 250]][:, :, sensors].reshape(coef.shape[0], -1)  # t = 1, 3, 5
    for name, rule in (("joint", post.rule), ("marginal", post.marginal_rule())):
        moments = rule_moment_errors(post, rule)
        pred = _prediction_errors(post, name, later, basis)
        print(f"{name:8s} cov rel err {moments['covariance_rel_error']:.2e}, corr err "
              f"{moments['correlation_error']:.3f}; prediction (max over 12 outputs): mean err "
              f"{pred['mean']:.2e} std, std rel err {pred['std']:.2e}, q95 rel err "
              f"{pred['q95']:.2e}")


if __name__ == "__main__":
    main()
