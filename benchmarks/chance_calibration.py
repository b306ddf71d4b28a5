"""Calibration of the chance constraints in the measured-state loop (realised vs. allowed risk).

For each case and each δ of ``smpc.chance.delta_sweep``, runs the measured-state loop with
online learning (``smpc.feedback: measured``, the stage's settings from ``--config``) over
the ``smpc.n_true`` true plants (the same draws and per-plant noise as the ``smpc`` stage)
with the chance constraint tightened by each quantile of ``--quantiles`` (``gaussian``:
μ + Φ⁻¹(1 − δ)σ; ``pce``: the (1 − δ) quantile of the row's PCE under the posterior) and
each ε_P of ``--epsilon`` (``zero``: the quantile alone, which is what calibration is
about; ``nominal``: the untightened C μ ≤ b, whose rate says whether the constraint binds;
``measured``: the stage's ε_P from ``reference.h5``; ``conformal``: the split-conformal
ε_P(t) of :mod:`pinnpce.smpc.experiments.conformal_margin`, the back-off at
δ_ξ = (1 − f) δ). Prints, per
run, the empirical violation rate (worst step: the largest share of plants violating at one
time step, the stage's ``violation_rate``), its Clopper–Pearson 95 % interval over the
plants, rate/δ, the tracking error of the plants
(:func:`pinnpce.smpc.experiments.metrics.sample_tracking_error`), the back-off split
(quantile / ε_P / estimate noise, :func:`pinnpce.smpc.experiments.metrics.backoff_shares`)
and the median update time.

Reads ``<results>/<case>/pce/fields.h5`` and ``reference.h5`` (no training); e.g.::

    OMP_NUM_THREADS=1 python benchmarks/chance_calibration.py --cases ns \\
        --quantiles gaussian pce --epsilon zero

A run is one measured batch per (quantile, ε_P, δ): about as long as one constrained loop
of the ``smpc`` stage each (NS: ~1.5 min on one busy core).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pinnpce.config import load_config, stage_params
from pinnpce.pdes import CASES
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.conformal_margin import ConformalMargin, tightening_at
from pinnpce.smpc.experiments.experiment import Experiment, run_batch
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.metrics import (
    backoff_shares,
    binomial_interval,
    sample_tracking_error,
    violation_rates,
    worst_step_violations,
)
from pinnpce.smpc.experiments.plant_batch import sweep_deltas, true_parameter_batch
from pinnpce.stages.smpc import (
    read_case_fields,
    resolve_epsilon,
    resolve_model_error,
    smpc_settings,
)


def run_case(name: str, config: dict, results: Path, quantiles: list[str], epsilons: list[str],
             n_true: int | None = None, deltas: list[float] | None = None,
             conformal_score: str = "absolute") -> list[dict]:
    params = stage_params(config, name, "smpc")
    inputs = {"fields": results / name / "pce" / "fields.h5",
              "reference": results / name / "reference" / "reference.h5"}
    art, case = read_case_fields("chance_calibration", name, params, inputs, {}, ())
    base = smpc_settings(name, params).with_measurement(learning=True)
    if n_true is not None:
        base = replace(base, n_true=int(n_true))
    if deltas is not None:
        base = base.with_chance(delta_sweep=tuple(float(d) for d in deltas))
    if not base.chance.enabled:
        print(f"{name}: no chance constraint in {name}.smpc.chance; skipped")
        return []
    seed = int(params["seed"])
    eps_by_name: dict = {"zero": 0.0, "nominal": 0.0}
    if "measured" in epsilons:
        eps_by_name["measured"], _ = resolve_epsilon(base.with_chance(epsilon_p="measured"),
                                                     inputs, case, art)
    if "conformal" in epsilons:
        eps_by_name["conformal"], _ = resolve_epsilon(
            base.with_chance(epsilon_p="conformal", conformal_score=conformal_score), inputs,
            case, art, seed=seed)
    sigma_m = resolve_model_error(base, inputs, case, art)
    xi_true, nu_true = true_parameter_batch(case, int(base.n_true), seed)
    ids = np.arange(nu_true.size)
    rows = []
    for quantile in quantiles:
        for eps_name in epsilons:
            eps = eps_by_name[eps_name]
            for delta in sweep_deltas(base):
                settings, run_eps = tightening_at(base.with_chance(quantile=quantile), delta,
                                                  eps)
                setup = build_setup(case, art.datasets, settings, epsilon_p=run_eps,
                                    with_constraints=True, tightened=eps_name != "nominal")
                if isinstance(eps, ConformalMargin):
                    setup.constraints = setup.constraints.with_epsilon_profile(
                        eps.epsilon_profile(delta))
                    setup.controller.constraints = setup.constraints
                model = measurement_model(case, art.datasets, settings, setup,
                                          model_error_std=sigma_m)
                start = time.perf_counter()
                batch = run_batch(case, setup, model, nu_true, ids, seed, art.datasets)
                wall = time.perf_counter() - start
                con = setup.constraints
                samples = batch.states()[1:]                              # (K, B, n)
                rate = violation_rates(con.rows, con.bounds, samples)["max_step"]
                count = worst_step_violations(con.rows, con.bounds, samples)
                low, high = binomial_interval(count, samples.shape[1])
                view = Experiment(case, setup, np.zeros(0), xi_true, batch, batch.states(),
                                  measurement=model)
                label = f"conformal:{conformal_score}" if eps_name == "conformal" else eps_name
                row = {"case": name, "quantile": quantile, "epsilon_p": label,
                       "delta": float(delta), "delta_xi": float(con.delta_rows.max()),
                       "epsilon_p_max": float(con.epsilon_rows().max()),
                       "violation_rate": float(rate),
                       "ci_low": float(low), "ci_high": float(high),
                       "rate_over_delta": float(rate) / float(delta),
                       "tracking_error": sample_tracking_error(view, batch.states()),
                       **backoff_shares(view, batch),
                       "update_ms_median": 1e3 * float(np.median(
                           batch.stacked("update_seconds"))),
                       "n_fallback": int(batch.n_fallback()), "wall_s": wall}
                print(json.dumps(row), flush=True)
                rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", nargs="+", default=["config/config.yaml"],
                        help="config files, later ones overlaying (e.g. config/config.yaml "
                             "config/quick.yaml)")
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--cases", nargs="+", default=list(CASES))
    parser.add_argument("--quantiles", nargs="+", default=["gaussian", "pce"],
                        choices=["gaussian", "cantelli", "pce"])
    parser.add_argument("--epsilon", nargs="+", default=["zero"],
                        choices=["zero", "nominal", "measured", "conformal"])
    parser.add_argument("--conformal-score", default="absolute",
                        choices=["absolute", "increment"],
                        help="smpc.chance.conformal_score of --epsilon conformal")
    parser.add_argument("--deltas", type=float, nargs="+", default=None,
                        help="risk levels in place of smpc.chance.delta_sweep")
    parser.add_argument("--n-true", type=int, default=None,
                        help="fewer true plants than smpc.n_true (a quick check only)")
    parser.add_argument("--out", type=Path, default=None, help="also write the rows as JSON")
    args = parser.parse_args()
    config = load_config(args.config, known_cases=list(CASES))
    rows = []
    for name in args.cases:
        rows += run_case(name, config, args.results, args.quantiles, args.epsilon, args.n_true,
                         args.deltas, args.conformal_score)
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
