"""The SQP's chance-row screening (``smpc.row_screening``) and its safeguard.

A constructed problem (quadratic cost, curved rows g_j = a_jᵀθ + c‖θ‖² − b_j) where a row
that is screened out at the start (g ≤ −τ) becomes active at the solution, so the
safeguard is needed: (a) a row that comes within τ at an accepted iterate joins the working
set before the next QP; (b) a step that would be accepted while a screened-out row is
violated is not taken, the QP re-solved at the same point with that row; (c) the update
stops only with every screened-out row at g ≤ −τ, a KKT point of the full problem. Each is
compared against the unscreened SQP (plans to 1e-9) and against scipy SLSQP on the full
problem (plans to 1e-6; SLSQP stops at ftol 1e-14). On the maps: the discretized map's
screened adjoint gives the full Jacobian's rows W to round-off, and a screened update the
same plan as the unscreened one to 1e-9 with fewer rows linearised.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.control.row_screening import RowScreen
from pinnpce.smpc.control.sqp import CallbackModel, sqp_solve
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings
from pinnpce.smpc.loops.loop import run_loop

#: the rows' curvature c of g_j = a_jᵀθ + c‖θ‖² − b_j
CURVATURE = 0.1


class CurvedRows:
    """J = ‖θ − t‖², g_j = a_jᵀθ + c‖θ‖² − b_j, with a record of the rows linearised."""

    def __init__(self, target: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
        self.target, self.a, self.b = target, a, b
        self.linearized: list[np.ndarray] = []  # W of each Jacobian formed (all: arange(p))

    def objective(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        r = theta - self.target
        return float(r @ r), 2.0 * r

    def values(self, theta: np.ndarray) -> np.ndarray:
        return self.a @ theta + CURVATURE * (theta @ theta) - self.b

    def rows(self, theta: np.ndarray):  # noqa: ANN201
        def jacobian(index: np.ndarray | None = None) -> np.ndarray:
            index = np.arange(self.b.size) if index is None else np.asarray(index)
            self.linearized.append(index)
            return self.a[index] + 2.0 * CURVATURE * theta[None, :]

        return self.values(theta), jacobian

    def model(self, hessian_scale: float) -> CallbackModel:
        """H = 2·scale·I (scale 1: the exact Hessian of J; 2: half steps, more iterations)."""
        return CallbackModel(self.objective, self.rows,
                             2.0 * hessian_scale * np.eye(self.target.size), "daqp",
                             screens_rows=True)


def _problem(b0: float) -> CurvedRows:
    """Row 0 (θ₁ + c‖θ‖² ≤ b0) binds at the solution (target θ₁ = 3); rows 1, 2 never
    come near (g ≤ −3)."""
    a = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    return CurvedRows(np.array([3.0, 0.5, -0.5]), a, np.array([b0, 5.0, 5.0]))


def _solve(problem: CurvedRows, tau: float | None, hessian_scale: float):  # noqa: ANN202
    lower, upper = np.full(3, -5.0), np.full(3, 5.0)
    return sqp_solve(problem.model(hessian_scale), np.zeros(3), lower, upper, penalty=1e4,
                     tol=1e-13, max_iter=200, row_screening=tau)


def _slsqp(problem: CurvedRows) -> np.ndarray:
    res = scipy.optimize.minimize(
        lambda th: problem.objective(th)[0], np.zeros(3), jac=lambda th: problem.objective(th)[1],
        method="SLSQP", bounds=[(-5.0, 5.0)] * 3,
        constraints=[{"type": "ineq", "fun": lambda th: -problem.values(th),
                      "jac": lambda th: -problem.rows(th)[1]()}],
        options={"ftol": 1e-14, "maxiter": 500})
    assert res.success, res.message
    return res.x


#: the KKT residual the SQP's stopping test leaves (predicted merit decrease ≤ 1e-13·J,
#: about ½dᵀHd, so ‖d‖ ≈ 3e-7 and ‖∇L‖ = ‖H d‖ ≈ 1e-6 with H = 4I)
KKT_TOL = 2e-6


def _full_kkt_residual(problem: CurvedRows, x: np.ndarray, tau: float) -> float:
    """(c): the KKT residual of x for the FULL problem with zero multipliers on the rows at
    g ≤ −τ: λ (p,) by least squares on the other rows, zero on these; the largest of
    |∇J + Gᵀλ| over all rows' G (x interior to the box), max(g, 0), max(−λ, 0), |λ g|."""
    g = problem.values(x)
    jac = problem.rows(x)[1]()
    gradient = problem.objective(x)[1]
    near = g > -tau
    assert np.all(np.abs(x) < 5.0)
    lam = np.zeros(g.size)
    lam[near] = np.linalg.lstsq(jac[near].T, -gradient, rcond=None)[0]
    return float(max(np.max(np.abs(gradient + jac.T @ lam)), np.max(g, initial=0.0),
                     np.max(-lam, initial=0.0), np.max(np.abs(lam * g))))


def test_row_active_only_after_the_start_joins_at_an_accepted_iterate() -> None:
    """(a) half steps (H = 4I): row 0 at g = −2 at θ₀ (out of W with τ = 0.5), g = −0.275
    after the first accepted step (no violation, so no re-solve): it is linearised from the
    second QP on, and the update reaches the full problem's optimum with it binding."""
    problem = _problem(2.0)
    res = _solve(problem, 0.5, hessian_scale=2.0)
    assert res.success and res.screen_resolves == 0
    first, second = problem.linearized[0], problem.linearized[1]
    assert first.size == 0 and list(second) == [0]
    reference = _problem(2.0)
    full = _solve(reference, None, hessian_scale=2.0)
    np.testing.assert_allclose(res.x, full.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.x, _slsqp(_problem(2.0)), rtol=0, atol=1e-6)
    assert abs(problem.values(res.x)[0]) <= 1e-9  # the screened-out row binds at the end
    assert res.rows_linearized < full.rows_linearized
    assert _full_kkt_residual(problem, res.x, 0.5) <= KKT_TOL


def test_violating_step_is_not_taken_and_the_qp_is_resolved() -> None:
    """(b) the exact Hessian: the first QP (no rows) steps to the target, where row 0
    (g = −1 at θ₀, out of W with τ = 0.1) is violated; the step is refused, row 0 added
    and the QP re-solved at θ₀; the result is the full problem's optimum."""
    problem = _problem(1.0)
    res = _solve(problem, 0.1, hessian_scale=1.0)
    assert res.success and res.screen_resolves == 1
    assert problem.linearized[0].size == 0 and list(problem.linearized[1]) == [0]
    full = _solve(_problem(1.0), None, hessian_scale=1.0)
    np.testing.assert_allclose(res.x, full.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.x, _slsqp(_problem(1.0)), rtol=0, atol=1e-6)
    assert res.max_violation <= 1e-9 and not res.infeasible
    assert _full_kkt_residual(problem, res.x, 0.1) <= KKT_TOL


def test_without_the_safeguard_the_violating_step_would_be_taken() -> None:
    """The safeguard is needed here: the screened QP's full step lands where row 0 is
    violated by 2.4, and the merit (μ = 0: no row in the QP yet) accepts it."""
    problem = _problem(1.0)
    assert problem.values(problem.target)[0] > 2.0
    screen = RowScreen(3, 3, 0.1)
    screen.grow(screen.near_outside(problem.values(np.zeros(3))))
    assert not screen.kept.any()
    trial = problem.model(1.0).evaluate(problem.target)
    added = screen.safeguard(trial.rows, trial.rows)
    assert added is not None and list(np.flatnonzero(added)) == [0]


def test_failed_line_search_adds_the_rows_near_at_its_trials() -> None:
    """(b) a failed line search (no trial accepted): the rows outside W with g > −τ at some
    trial join W; none such: a true failure (None)."""
    screen = RowScreen(4, 2, 0.1)
    screen.grow(np.array([True, False, False, False]))
    worst = np.array([0.5, -0.05, -0.5, 0.2])
    added = screen.safeguard(None, worst)
    assert added is not None and list(np.flatnonzero(added)) == [1, 3]
    assert screen.safeguard(None, np.array([0.5, -0.2, -0.5, -0.3])) is None


def test_stop_needs_every_screened_out_row_strictly_inactive() -> None:
    """(c) the stopping test's second half."""
    screen = RowScreen(3, 2, 0.1)
    screen.grow(np.array([True, False, False]))
    assert screen.inactive_outside(np.array([0.0, -0.1, -2.0]))
    assert not screen.inactive_outside(np.array([0.0, -0.09, -2.0]))
    assert RowScreen(3, 2, None).inactive_outside(np.array([1.0, 1.0, 1.0]))


def test_working_set_indices_map_between_the_full_and_the_screened_rows() -> None:
    """[G; I; −I] (p = 5, K = 3) <-> [G_W; I; −I] (W = {1, 3}); rows outside W dropped."""
    screen = RowScreen(5, 3, 0.1)
    screen.grow(np.array([False, True, False, True, False]))
    full = np.array([3, 1, 5, 7, 10])  # rows 3, 1; upper 0, 2; lower 2
    qp = screen.to_qp(full)
    np.testing.assert_array_equal(qp, [1, 0, 2, 4, 7])
    np.testing.assert_array_equal(screen.from_qp(qp), full)
    np.testing.assert_array_equal(screen.to_qp(np.array([0, 4, 6])), [3])  # rows 0, 4 out
    screen.add_working_rows(np.array([4, 6]))
    assert screen.kept[4] and screen.index().tolist() == [1, 3, 4]


def test_bad_tau_is_refused() -> None:
    with pytest.raises(ValueError, match="smpc.row_screening"):
        RowScreen(3, 2, -0.1)


def _allen_cahn(fields: dict, horizon: int, tau: float | None, upper: float):  # noqa: ANN202
    settings = paper_smpc("allen_cahn", {"horizon": horizon, "n_true": 2, "tol": 1e-12,
                                         "max_iter": 300, "row_screening": tau,
                                         "chance": {"enabled": True, "upper": upper}})
    return build_setup(get_case("allen_cahn"), fields, settings, with_constraints=True,
                       actuators=ActuatorSettings("fourier", 5, None))


def test_adjoint_model_screened_rows_are_the_full_jacobian_rows(allen_cahn_fields: dict
                                                                ) -> None:
    """The discretized map's batched adjoint with the cotangents of W only: G_W equal to the
    rows W of the full G, and the same ∇J, to round-off (1e-14 of the largest entry: the
    batched transforms' rounding depends on the batch size)."""
    setup = _allen_cahn(allen_cahn_fields, 4, None, 0.3)
    ctrl = setup.controller
    model = ctrl._sqp_model(setup.reference(1 + np.arange(4)), 4)
    theta = np.linspace(-0.3, 0.4, ctrl.blocking.moves(4) * ctrl.m)
    full = model.linearize(model.evaluate(theta))
    for index in (np.array([0, 2, 3]), np.array([1]), np.array([], dtype=np.int64)):
        part = model.linearize(model.evaluate(theta), index)
        scale = np.abs(full.jacobian).max()
        np.testing.assert_allclose(part.jacobian, full.jacobian[index], rtol=0,
                                   atol=1e-14 * scale)
        np.testing.assert_allclose(part.gradient, full.gradient, rtol=0,
                                   atol=1e-14 * np.abs(full.gradient).max())


@pytest.mark.parametrize("upper", [0.3, 0.6])
def test_screened_discretized_update_is_the_unscreened_plan(allen_cahn_fields: dict,
                                                            upper: float) -> None:
    """Allen–Cahn, horizon 6, u ≤ upper at the sensor (0.3: rows bind; 0.6: some rows far
    from active): the screened update's plan equals the unscreened one to 1e-9."""
    out = {}
    for tau in (None, 0.03):
        setup = _allen_cahn(allen_cahn_fields, 6, tau, upper)
        ctrl = setup.controller
        res = ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())), None)
        assert res.status == "optimal", res.status
        out[tau] = res
    np.testing.assert_allclose(out[0.03].v, out[None].v, rtol=0, atol=1e-9)
    assert out[0.03].rows_linearized <= out[None].rows_linearized
    if upper == 0.6:  # rows far from active: screened out
        assert out[0.03].rows_linearized < out[None].rows_linearized


def test_bad_row_screening_is_a_one_line_error_naming_the_key(allen_cahn_fields: dict) -> None:
    with pytest.raises(Exception, match="row_screening") as err:
        _allen_cahn(allen_cahn_fields, 4, -0.5, 0.3)
    assert "\n" not in str(err.value).strip()


def test_screened_warm_started_closed_loop_is_the_unscreened_loop(allen_cahn_fields: dict
                                                                  ) -> None:
    """A closed loop on the discretized map (shifted plans and working sets, whose rows join
    the next update's W): the screened loop's inputs equal the unscreened to 1e-9."""
    inputs, rows = {}, {}
    for tau in (None, 0.03):
        setup = _allen_cahn(allen_cahn_fields, 6, tau, 0.45)
        solve, results = setup.controller.solve, []

        def recorded(*args, solve=solve, results=results):  # noqa: ANN002, ANN202
            results.append(solve(*args))
            return results[-1]

        setup.controller.solve = recorded
        loop = run_loop(replace(setup.loop_problem(), n_steps=12, update_every=3),
                        setup.make_plant(np.array([0.3])))
        assert "fallback" not in loop.statuses
        inputs[tau], rows[tau] = loop.inputs, sum(r.rows_linearized for r in results)
    np.testing.assert_allclose(inputs[0.03], inputs[None], rtol=0, atol=1e-9)
    assert rows[0.03] < rows[None]
