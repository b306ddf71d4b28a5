"""Small synthetic artifacts in the layouts of docs/INTERFACES.md, written with pinnpce.io.

These exercise the plotting functions (a unit test of plotting: the pipeline's own
artifacts are checked by the end-to-end workflow test). The values are closed forms, so
what a figure draws can be checked against them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")

from pinnpce.config import artifact_paths  # noqa: E402
from pinnpce.io import write_artifact  # noqa: E402

NU = 0.01 * (1 + 0.2 * np.array([-0.9061798, -0.5384693, 0.0, 0.5384693, 0.9061798]))


def burgers_mean(x: np.ndarray, t: np.ndarray, nu: float = 0.01) -> np.ndarray:
    """Cole–Hopf solution (eq. burgers_analytical) on the (nt, nx) grid."""
    tt, xx = np.meshgrid(t, x, indexing="ij")
    e = np.exp(-np.pi**2 * nu * (tt - 5.0))
    return 2 * nu * np.pi * e * np.sin(np.pi * xx) / (2 + e * np.cos(np.pi * xx))


def _fields_1d(path: Path, kind: str, t: np.ndarray, x: np.ndarray, mean: np.ndarray,
               std: np.ndarray) -> None:
    nodes = np.linspace(-0.9, 0.9, 5)[:, None]
    node_fields = mean[None, None] * (1 + 0.01 * nodes[:, :, None, None])
    write_artifact(path, kind, {
        "t": t, "x": x, "nodes": nodes, "weights": np.full(5, 0.2),
        "node_fields": node_fields, "mean": mean[None], "std": std[None],
        "coefficients": np.stack([mean[None], std[None]]),
        "multi_indices": np.array([[0], [1]]),
    }, attrs={"case": "burgers", "components": ["u"], "families": ["legendre"], "order": 1})


def _decay(path: Path, rate: float = 6.0) -> None:
    degree = np.arange(11)
    reference = 0.24 * (degree + 1.0) ** (-rate)
    write_artifact(path, "decay", {"degree": degree, "pinn_norms": reference * 1.05,
                                   "reference_norms": reference},
                   attrs={"r_fit": rate, "fit_min_degree": 2, "n_nodes": 15,
                          "geometric_rate": 1.0, "norm": "L2(D) by the rectangle rule"})


def _closed_loop_1d(path: Path, t_end: float, nx: int = 48, sweep: bool = False) -> None:
    """The smpc stage's layout (pinnpce.stages.smpc) for Burgers/KdV."""
    t = np.linspace(0.0, t_end, 26)
    x = np.linspace(0.0, 4.0, nx, endpoint=False)
    reference = 0.4 * np.sin(3 * np.pi * x[None] / 8) * (0.9 + 0.3 * np.cos(t[:, None]))
    predicted = reference + 0.01 * np.cos(x[None]) + 0.3
    plant = predicted + 0.02
    control_t = t[:-1]
    datasets = {
        "t": t, "x": x, "control": 0.1 * np.sin(control_t), "control_t": control_t,
        "open_loop_control": 0.09 * np.sin(control_t + 0.1),
        "predicted_mean": predicted, "predicted_std": np.full_like(predicted, 1e-3),
        "mean": predicted, "plant_mean": plant, "reference": reference,
        "uncontrolled_mean": reference * 0.5, "update_steps": np.arange(0, 25, 5),
        "solve_seconds": np.full(5, 0.002),
    }
    rng = np.random.default_rng(0)
    rows_true = rng.normal(0.0, 1.0, size=(64, len(t), 2))
    datasets.update({"constraint_rows": np.eye(2, nx), "constraint_bounds": np.array([1.5, 2.0]),
                     "constrained_rows_true": rows_true,
                     "constrained_rows_true_untightened": rows_true + 1.0})
    # the measured-state loop's learning datasets (pinnpce.smpc.experiments.measured_artifact)
    xi_true = np.linspace(-0.9, 0.9, 8)
    contraction = np.exp(-np.arange(5.0))
    datasets.update({
        "xi_true": xi_true,
        "posterior_mean": np.concatenate([xi_true, np.zeros(5)])[:, None] * (1 - contraction),
        "posterior_std": np.full((13, 1), 0.5) * contraction + 0.01,
        "backoff_quantile": 0.02 * (1 + contraction)[None, :, None] * np.ones((8, 1, 2)),
        "backoff_noise": np.full((8, 5, 2), 0.004), "epsilon_p": np.array([0.01, 0.012]),
        "plant_mean_no_learning": plant + 0.01,
    })
    if sweep:
        datasets.update({"deltas": np.array([0.05, 0.1, 0.2]),
                         "violation_rate": np.array([0.01, 0.04, 0.1]),
                         "violation_rate_untightened": np.array([0.2, 0.3, 0.4])})
    write_artifact(path, "closed_loop", datasets, attrs={
        "delta": 0.1, "violation_rate": 0.05, "violation_rate_untightened": 0.3,
        "n_plant_samples": 64, "solve_ms_median": 2.0, "settings": {"input_bounds": None},
        "constraint_labels": ["u(x_0) <= 1.5", "u(x_1) <= 2"]})


def _actuator_sweep(path: Path, nx: int = 48) -> None:
    """The actuator_sweep stage's layout
    (pinnpce.smpc.experiments.actuator_sweep.sweep_datasets)."""
    x = np.linspace(0.0, 4.0, nx, endpoint=False)
    times = np.array([1.0, 2.0, 3.0])
    counts = np.array([1, 4, 16])
    reference = 0.4 * np.sin(3 * np.pi * x[None] / 8) * (0.9 + 0.3 * np.cos(times[:, None]))
    best = np.array([0.5, 0.1, 0.01])[:, None] * np.ones((1, times.size))
    mean = reference[None] * (1 + np.array([0.5, 0.12, 0.011])[:, None, None])
    write_artifact(path, "actuator_sweep", {
        "counts": counts, "report_times": times, "x": x, "reference": reference,
        "tracking_rel_l2": 1.1 * best, "best_rel_l2": best, "mean": mean,
        "best_mean": reference[None] * (1 + best[:, :, None]),
        "solve_ms_median": np.array([2.0, 20.0, 90.0])})


def taylor_green(x: np.ndarray, y: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """(2, nt, nx, ny) velocity A(t) (−sin y cos x, sin x cos y)."""
    xx, yy = np.meshgrid(x, y, indexing="ij")
    phi = np.stack([-np.sin(yy) * np.cos(xx), np.sin(xx) * np.cos(yy)])
    return amplitude[None, :, None, None] * phi[:, None]


def _ns_fields(path: Path, kind: str = "pce_fields", scale: float = 1.0) -> None:
    t = np.linspace(0.0, 5.0, 11)
    x = y = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    amplitudes = np.exp(-2 * NU[:, None] * t[None])
    mean_a, std_a = amplitudes.mean(0), amplitudes.std(0)
    velocity = scale * taylor_green(x, y, mean_a)
    pressure = np.zeros((1, *velocity.shape[1:]))
    write_artifact(path, kind, {
        "t": t, "x": x, "y": y, "mean": np.concatenate([velocity, pressure]),
        "std": np.concatenate([np.abs(taylor_green(x, y, std_a)), pressure]),
    }, attrs={"case": "ns", "components": ["u", "v", "p"], "families": ["legendre"],
              "order": 3})


def _ns_closed_loop(path: Path) -> None:
    """The smpc stage's NS layout: amplitudes only, no spatial grid."""
    t = np.linspace(0.0, 5.0, 51)
    reference = 0.95 + 0.05 * np.cos(2 * np.pi * t / 5.0)
    uncontrolled = np.exp(-0.02 * t)
    controlled = reference + 1e-3 * np.sin(t)
    control_t = t[:-1]
    std, std_unc = np.full_like(t, 1e-3), 0.004 * t
    write_artifact(path, "closed_loop", {
        "t": t, "control": 0.05 * np.cos(control_t), "control_t": control_t,
        "amplitude_reference": reference, "amplitude_mean": controlled,
        "amplitude_uncontrolled": uncontrolled, "amplitude_std": std,
        "amplitude_uncontrolled_std": std_unc,
        "tracking_error": (controlled - reference) ** 2 + std**2,
        "tracking_error_uncontrolled": (uncontrolled - reference) ** 2 + std_unc**2,
        "solve_seconds": np.full(len(control_t), 0.004),
    }, attrs={"settings": {"input_bounds": [-0.1, 0.1]}, "delta": 0.1,
              "violation_rate": 0.0, "solve_ms_median": 4.0})


def _ns_validation(path: Path) -> None:
    """The validate stage's Taylor–Green layout (pinnpce.stages.validate)."""
    t = np.linspace(0.0, 5.0, 11)
    amplitudes = np.exp(-2 * NU[:, None] * t[None])
    mean, std = amplitudes.mean(0), amplitudes.std(0)
    runs = 1 + np.array([1e-5, -2e-5, 3e-5])[:, None]
    write_artifact(path, "validation", {
        "t": np.linspace(0.0, 5.0, 21), "amplitude_t": t, "amplitude_pce_mean": mean,
        "amplitude_mc_mean": mean * (1 + 1e-5), "amplitude_mc_mean_runs": mean * runs,
        "amplitude_pce_std": std, "amplitude_mc_std": std * (1 + 2e-4),
        "amplitude_mc_std_runs": std * (runs + 2e-4),
        **_budget_datasets(),
    }, attrs={"mc_mean_rel": 1e-5, "mc_std_rel": 2e-4},
        provenance={"config": {"validate": {"mc_samples": 50000}}})


def _budget_attrs() -> dict[str, float]:
    return {"budget_order": 3, "budget_n_nodes": 5, "budget_n_terms": 4,
            "budget_truncation": 1e-5, "budget_truncation_fit": 3e-5,
            "budget_quadrature_max": 1e-7, "budget_pinn_term": 2e-3,
            "budget_pinn_term_paper": 5e-4, "budget_bound": 5.7e-3,
            "budget_bound_paper": 1.4e-3, "budget_bound_measured_terms": 2e-3,
            "budget_measured": 1e-3, "budget_c_r": 0.3, "budget_r": 7.0,
            "budget_c_quad": 10.0, "budget_kappa": 9.0}


def _budget_datasets() -> dict[str, np.ndarray]:
    """The validate stage's budget datasets: scalars and the P and N_s sweeps."""
    n_nodes = np.arange(2, 9)
    return {**{key: np.asarray(value) for key, value in _budget_attrs().items()},
            "budget_truncation_by_order": 0.03 * (1.0 + np.arange(10)) ** -7.0,
            "budget_quadrature_n_nodes": n_nodes,
            "budget_quadrature_max_error": 10.0 * n_nodes ** -9.0}


def _sobol_datasets() -> dict[str, np.ndarray]:
    """The M > 1 validate stage's Sobol datasets (pinnpce.analysis.sobol_study), M = 2."""
    first = np.array([[0.62, 0.62, 0.58], [0.35, 0.37, 0.42]])
    total = first + 0.01
    return {"sobol_times": np.array([1.0, 3.0, 5.0]), "sobol_pce_first": first,
            "sobol_pce_total": total, "sobol_reference_first": first + 1e-4,
            "sobol_reference_total": total + 1e-4, "sobol_mc_first": first - 0.003,
            "sobol_mc_total": total + 0.004, "sobol_mc_first_halfwidth": np.full((2, 3), 0.01),
            "sobol_mc_total_halfwidth": np.full((2, 3), 0.009)}


def _train_log(path: Path) -> None:
    steps = np.arange(0, 1000, 10)
    wall = steps * 0.01
    val_step = np.arange(0, 1000, 100)
    val = 0.5 * np.exp(-val_step / 200.0)
    write_artifact(path, "train_log", {
        "step": steps, "loss": np.exp(-steps / 300.0), "loss_pde": np.exp(-steps / 300.0),
        "loss_ic": np.exp(-steps / 250.0), "loss_bc": np.exp(-steps / 400.0),
        "lr": np.full(len(steps), 1e-3), "wall_seconds": wall, "val_step": val_step,
        "val_rel_l2": val, "val_wall_seconds": val_step * 0.01,
    }, attrs={"train_seconds": 10.0, "stop_reason": "max_steps"})


def _mc_smpc(path: Path) -> None:
    """The baseline stage's layout (pinnpce.stages.baseline)."""
    write_artifact(path, "mc_smpc", {
        "n_samples": np.array([10000]), "solve_ms_median": np.array([500.0]),
        "extrapolated": np.array([1]), "pce_solve_ms": np.array([2.0, 2.5, 1.5]),
        "pce_nfev": np.array([30, 28, 31]), "solve_ms_a": np.array([500.0, 520.0, 480.0]),
        "solve_ms_b": np.array([60.0, 55.0, 58.0]), "solve_ms_c": np.array([3.0, 3.2, 2.9]),
    }, attrs={"case": "burgers", "n_samples": 10000, "solve_ms_median": 500.0,
              "variant": "a", "how_a": "rollout per sample x cost evaluations (extrapolated)",
              "how_b": "PINN-PCE predictor over the samples (measured updates)",
              "how_c": "precomputed moments (measured updates)"})


def write_all(results: Path) -> dict[tuple[str, str, str], Path]:
    """Every artifact a figure reads, at its pipeline path under ``results``."""
    paths: dict[tuple[str, str, str], Path] = {}
    t_end = {"burgers": 5.0, "kdv": 2.0, "ns": 5.0}
    for case in ("burgers", "kdv", "ns"):
        for stage in ("train", "reference", "project", "decay", "validate", "smpc",
                      "baseline"):
            for out, path in artifact_paths(case, stage, results)["outputs"].items():
                paths[(case, stage, out)] = path
        _train_log(paths[(case, "train", "log_h5")])
        paths[(case, "train", "model")].parent.mkdir(parents=True, exist_ok=True)
        paths[(case, "train", "model")].write_bytes(b"not read by any figure")
        _decay(paths[(case, "decay", "decay")])
        _mc_smpc(paths[(case, "baseline", "baseline")])
        if case == "ns":
            _ns_fields(paths[(case, "project", "fields")])
            _ns_fields(paths[(case, "reference", "fields")], "reference_fields", scale=0.98)
            _ns_closed_loop(paths[(case, "smpc", "closed_loop")])
            _ns_validation(paths[(case, "validate", "validation")])
            continue
        t = np.linspace(0.0, t_end[case], 41)
        x = np.linspace(0.0, 4.0, 64, endpoint=False)
        mean = burgers_mean(x, t)
        _fields_1d(paths[(case, "project", "fields")], "pce_fields", t, x, mean * 1.02,
                   0.1 * np.abs(mean))
        _fields_1d(paths[(case, "reference", "fields")], "reference_fields", t, x, mean,
                   0.1 * np.abs(mean))
        write_artifact(paths[(case, "validate", "validation")], "validation",
                       {"t": t, "mean_rel_l2_t": 0.02 + 0.001 * t, **_budget_datasets(),
                        **_sobol_datasets()}, attrs={"sobol_parameters": ["nu", "a"]})
        _closed_loop_1d(paths[(case, "smpc", "closed_loop")], t_end[case],
                        sweep=case == "burgers")
        sweep_path = artifact_paths(case, "actuator_sweep", results)["outputs"]["sweep"]
        _actuator_sweep(sweep_path)
    return paths


@pytest.fixture(scope="session")
def synthetic_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder holding every artifact a figure reads (session-wide, read-only)."""
    root = tmp_path_factory.mktemp("results")
    write_all(root)
    return root
