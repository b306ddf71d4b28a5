"""The QP/SOCP SMPC update for a map whose prediction is affine in the inputs.

For an :class:`~pinnpce.smpc.prediction.predictor.AffineMap` (e.g. the Taylor–Green amplitude)
the cost eq. smpc_cost is a convex quadratic in the free moves θ and the tightened
chance constraint eq. smpc_chance_tightened is a second-order cone constraint,

    C_j μ_i(θ) + Φ⁻¹(1 − δ_j) ‖(C_j d_{α,i}(θ))_α‖₂ + ‖C_j‖ ε_P − b_j ≤ s_{ij},

so one update is a QP/SOCP solved by cvxpy with the solver named explicitly
(CLARABEL, OSQP only without cone constraints, SCS), or (``dense``, the default) the
condensed problem in numpy: with input bounds only by the active-set method of
:mod:`pinnpce.smpc.control.box_qp`, with a chance constraint by SQP passes over a dual
active-set method (``smpc.qp_backend``: DAQP, :mod:`pinnpce.smpc.control.daqp_qp`, or
:mod:`pinnpce.smpc.control.active_set_qp`) (exact in one pass for the
linear ``pce`` rows; the cone rows of ``gaussian``/``cantelli`` are linearised).
The problem is compiled once (cvxpy DPP parameters for everything that depends on the
current state) and re-solved with new parameter values at every update. Slacks s ≥ 0
carry the penalty ``slack_penalty``·Σs; a failed solve applies the shifted previous plan.
"""

from __future__ import annotations

import logging
import time
import warnings
from typing import NamedTuple

import numpy as np

from pinnpce.smpc.control.box_qp import BoxQP
from pinnpce.smpc.control.controller import (
    HorizonController,
    SolveResult,
    blocking_matrix,
    evaluate_plan,
    moves_to_inputs,
    warm_moves,
)
from pinnpce.smpc.control.daqp_qp import QP_BACKENDS, DaqpQP, condensed_qp
from pinnpce.smpc.control.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.control.sqp import AffineMomentsModel, shift_working_set, sqp_solve
from pinnpce.smpc.prediction.predictor import AffineMap, AffineOffsetMap, MomentPredictor

__all__ = ["QPController", "QP_SOLVERS", "DenseUpdate"]

logger = logging.getLogger(__name__)

#: cvxpy solvers accepted by :class:`QPController` (no ECOS; OSQP has no cone support).
QP_SOLVERS = ("CLARABEL", "OSQP", "SCS", "dense")


class _HorizonData(NamedTuple):
    """The parts of one horizon's condensed QP that the map's gains leave alone: the cost,
    blocking B (N·m, K) and input set they came from, the row scales √(w q), √ρ'√(w q)
    (N, n), R½ (N·m or K, K) and the bounds of θ (K,)."""

    cost: TrackingCost
    b: np.ndarray
    inputs: InputSet
    scale_mean: np.ndarray
    scale_dev: np.ndarray
    r_half: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class QPController(HorizonController):
    """Convex QP/SOCP SMPC update for an affine prediction map (see module docstring).

    Args:
        predictor: moment predictor whose map is an
            :class:`~pinnpce.smpc.prediction.predictor.AffineMap` (``affine(n_steps)``).
        cost: weights of eq. smpc_cost.
        inputs: box input set (eq. smpc_input).
        horizon: N (N_p); shortened where the map covers fewer steps.
        blocking: move blocking (N_c free moves).
        constraints: tightened chance constraints or ``None``.
        solver: one of :data:`QP_SOLVERS`: a cvxpy solver, or ``dense``: the condensed
            problem in numpy, by :class:`pinnpce.smpc.control.box_qp.BoxQP` when there is no
            chance constraint (bounds only), with one by the SQP of
            :meth:`_dense_constrained` (the dual active-set method of ``qp_backend``).
        slack_penalty: weight of Σ s in the cost (exact penalty of the softened constraints).
        qp_backend: ``smpc.qp_backend``, the solver of the chance-constrained condensed QPs
            of ``dense`` (``daqp``: :class:`~pinnpce.smpc.control.daqp_qp.DaqpQP`,
            ``active_set``: :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`); the
            bound-only QP keeps :class:`~pinnpce.smpc.control.box_qp.BoxQP` either way (its
            cached factorisations: 14 µs against DAQP's 32 µs per NS update,
            ``benchmarks/casadi_compare.py``).
        per_move_penalty: charge R once per free move θ_c instead of once per horizon step
            (the paper's eq. NS_SMPC_cost charges every step: λ_a a_{k+min(i−1, N_c−1)}²).
    """

    def __init__(
        self,
        predictor: MomentPredictor,
        cost: TrackingCost,
        inputs: InputSet,
        horizon: int,
        blocking: MoveBlocking | None = None,
        constraints: ChanceConstraints | None = None,
        *,
        solver: str,
        slack_penalty: float,
        qp_backend: str,
        per_move_penalty: bool,
    ) -> None:
        if not isinstance(predictor.map, AffineMap):
            raise ValueError(
                "QPController needs an affine prediction map (with .affine(n_steps)); "
                "use GradientController (controller: lbfgsb) for this map"
            )
        if solver not in QP_SOLVERS:
            raise ValueError(f"smpc.qp_solver must be one of {QP_SOLVERS}, got {solver!r}")
        if solver == "OSQP" and constraints is not None and constraints.tightened \
                and constraints.quantile_kind != "pce":  # pce: linear rows, OSQP handles them
            # not refused: every such solve fails inside cvxpy and takes the fallback path,
            # which is how the failure handling is exercised (tests/reliability)
            logger.warning("smpc.qp_solver: OSQP cannot handle the second-order-cone tightened "
                           "chance constraint; every update will fail and fall back to the "
                           "shifted previous plan (use CLARABEL or SCS)")
        self._set_problem(predictor, cost, inputs, horizon, blocking, constraints)
        self.solver = solver
        self._cvxpy_solver = "CLARABEL" if solver == "dense" else solver
        self.slack_penalty = float(slack_penalty)
        if qp_backend not in QP_BACKENDS:
            raise ValueError(f"smpc.qp_backend must be one of {QP_BACKENDS}, got {qp_backend!r}")
        self.qp_backend = str(qp_backend)
        self.per_move_penalty = bool(per_move_penalty)
        self._compiled: dict[int, dict] = {}
        self._gain_moments: dict[int, tuple] = {}  # n_steps -> (gain, mean, dev, blocking)
        self.n_builds = 0  # cvxpy problems built (and canonicalised) so far
        self._dense_sqp: dict[int, tuple] = {}  # n_steps -> (mean gain, dev gain, QP object)
        self._dense_ws: tuple | None = None  # (time index, p, K, working set) of the last one
        self._horizon: dict[tuple, _HorizonData] = {}  # (N, n, per move) -> what gains leave

    def _dense_constrained(self, reference: np.ndarray, warm: np.ndarray | None, start: float,
                           n_steps: int) -> SolveResult:
        """``qp_solver: dense`` with a chance constraint: the condensed problem by the SQP of
        :mod:`pinnpce.smpc.control.sqp` on its exact quadratic cost (H = 2 AᵀA, factorised once
        while the gains hold) and the tightened rows linearised at the plan, each QP by the
        warm-started dual active-set method of ``qp_backend`` (DAQP or
        :mod:`pinnpce.smpc.control.active_set_qp`); the
        ``pce`` rows are linear with the back-off's weights fixed, so the first pass solves
        the update and the second confirms the weights (the cvxpy route re-solves up to 3
        times for the same). An infeasible QP is solved in the soft form with
        ``slack_penalty`` (the cvxpy slacks' penalty) and counted (``qp_softened``,
        status ``softened`` where the plan violates a row). The reported cost and row excess
        are the SQP's J and max(g, 0) at its plan (the same quantities as
        :func:`~pinnpce.smpc.control.controller.evaluate_plan`, from the condensed moments;
        ``per_move`` input penalties and the fallback plan are re-evaluated).

        ``reference`` (N', n), N' ≥ N; ``warm`` (N'', m) the previous plan or None.
        """
        return _dense_constrained_update(self, reference, warm, start, n_steps)

    # -- linear algebra of the affine prediction ------------------------------------------
    def _affine_moments(self, n_steps: int) -> tuple[np.ndarray, ...]:
        """Mean and deviations as affine maps of vec(θ)."""
        offset, gain = self.predictor.map.affine(n_steps)  # (N, S, n), (N, S, n, N·m)
        moments = self.predictor.moments
        cached = self._gain_moments.get(n_steps)
        if cached is not None and cached[0] is gain:  # the map returned the same gain array
            mean_gain, dev_gain, b = cached[1:]
        else:
            b = blocking_matrix(self.blocking, n_steps, self.m)
            g_t = (gain @ b).transpose(0, 3, 1, 2)  # (N, K, S, n): moveaxis(·, -1, 1)
            mean_gain = moments.mean(g_t).transpose(0, 2, 1)  # (N, n, K)
            dev_gain = moments.deviations(g_t).transpose(0, 2, 3, 1)  # (N, n_dev, n, K)
            if not gain.flags.writeable:  # only a read-only gain is safe to key by identity
                self._gain_moments[n_steps] = (gain, mean_gain, dev_gain, b)
        return moments.mean(offset), mean_gain, moments.deviations(offset), dev_gain, b

    def _condensed(self, n_steps: int, mean_gain: np.ndarray, dev_gain: np.ndarray,
                   b: np.ndarray) -> tuple[np.ndarray, ...]:
        """A_μ (N·n, K), A_d (N·n_dev·n, K) of the weighted residuals, their row scales
        √(w q) (N, n) and √ρ'·√(w q), and R½ (N·m or K, K) of the input penalty."""
        n_moves = b.shape[1]
        n = mean_gain.shape[1]
        n_dev = dev_gain.shape[1]
        fixed = self._horizon_data(n_steps, n, b)
        scale_mean, scale_dev = fixed.scale_mean, fixed.scale_dev  # (N, n)
        a_mean = (scale_mean[:, :, None] * mean_gain).reshape(n_steps * n, n_moves)
        a_dev = (scale_dev[:, None, :, None] * dev_gain).reshape(n_steps * n_dev * n, n_moves)
        return a_mean, a_dev, scale_mean, scale_dev, fixed.r_half

    def _horizon_data(self, n_steps: int, n: int, b: np.ndarray) -> _HorizonData:
        """What the condensed QP of ``n_steps`` needs besides the map's gains (kept while the
        cost, blocking, inputs and B (N·m, K) are the same objects; n the state size)."""
        key = (n_steps, n, self.per_move_penalty)
        found = self._horizon.get(key)
        if found is not None and found.cost is self.cost and found.b is b \
                and found.inputs is self.inputs:
            return found
        n_moves = b.shape[1]
        scale_mean, scale_dev = self.cost.residual_scales(n_steps, n)
        if self.per_move_penalty:
            r_half = np.diag(np.sqrt(np.tile(self.cost.input_weights(self.m), n_moves // self.m)))
        else:
            r_half = self.cost.input_residual(n_steps, self.m, b)  # (N·m, K)
        found = _HorizonData(self.cost, b, self.inputs, scale_mean, scale_dev, r_half,
                             np.tile(np.atleast_1d(self.inputs.lower), n_moves // self.m),
                             np.tile(np.atleast_1d(self.inputs.upper), n_moves // self.m))
        self._horizon[key] = found
        return found

    def _build(self, n_steps: int, mean_gain: np.ndarray, dev_gain: np.ndarray,
               b: np.ndarray) -> dict:
        a_mean, a_dev, scale_mean, scale_dev, r_half = self._condensed(n_steps, mean_gain,
                                                                        dev_gain, b)
        n_moves = b.shape[1]
        n = mean_gain.shape[1]
        n_dev = dev_gain.shape[1]
        fixed = self._horizon_data(n_steps, n, b)
        lower, upper = fixed.lower, fixed.upper
        if self.solver == "dense" and self.constraints is None:
            before = self._compiled.get(n_steps, {}).get("dense")
            if before is not None and before.keeps(b, scale_mean, lower):
                before.rebind(a_mean, a_dev, r_half)  # new nodes, same horizon: reuse the rest
                dense = before
            else:
                dense = DenseUpdate(self, n_steps, a_mean, a_dev, r_half, b, scale_mean,
                                    scale_dev, lower, upper)
            return {"dense": dense, "mean_gain": mean_gain, "dev_gain": dev_gain}
        import cvxpy as cp  # only here: the dense path never imports it (0.1 s)

        # cvxpy: everything that moves with the state or the map's nodes is a DPP parameter,
        # so a map rebuilt at new nodes (the learning loop) re-solves without re-compiling
        theta = cp.Variable(n_moves)
        c_mean = cp.Parameter(n_steps * n)
        c_dev = cp.Parameter(n_steps * n_dev * n)
        a_mean_p = cp.Parameter(a_mean.shape)
        a_dev_p = cp.Parameter(a_dev.shape)
        objective = (
            cp.sum_squares(a_mean_p @ theta + c_mean)
            + cp.sum_squares(a_dev_p @ theta + c_dev)
            + cp.sum_squares(r_half @ theta)
        )
        cons = [theta >= lower, theta <= upper]
        built = {"theta": theta, "c_mean": c_mean, "c_dev": c_dev, "scale_mean": scale_mean,
                 "scale_dev": scale_dev, "a_mean": a_mean_p, "a_dev": a_dev_p}
        if self.constraints is not None:
            objective = objective + self._cvxpy_chance_rows(built, cons, theta, n_steps, n_dev,
                                                            n_moves)
        _set_gains(built, n_steps, mean_gain, dev_gain, a_mean, a_dev)
        built["problem"] = cp.Problem(cp.Minimize(objective), cons)
        return built

    def _cvxpy_chance_rows(self, built: dict, cons: list, theta: object, n_steps: int,
                           n_dev: int, n_moves: int) -> object:
        """The tightened rows of the cvxpy problem (appended to ``cons``, their parameters to
        ``built``); returns the slack penalty term of the objective."""
        import cvxpy as cp

        assert self.constraints is not None
        rows = np.atleast_2d(self.constraints.rows)  # (q, n)
        n_rows = rows.shape[0]
        p_mean = cp.Parameter(n_steps * n_rows)
        p_dev = cp.Parameter(n_steps * n_rows * n_dev)
        slack = cp.Variable(n_steps * n_rows, nonneg=True)
        margin = cp.Parameter(n_steps * n_rows)  # b − ‖C‖ε_P (− C d with a disturbance)
        k_mean_p = cp.Parameter((n_steps * n_rows, n_moves))
        k_dev_p = cp.Parameter((n_steps * n_rows * n_dev, n_moves))
        built.update(k_mean_p=k_mean_p, k_dev_p=k_dev_p, rows=rows)
        if self.constraints.quantile_kind == "pce" and self.constraints.tightened:
            # the pce back-off m = wᵀ(C d) with w piecewise constant in d (exactly linear
            # for a row monotone in ξ): a linear constraint, w fixed per solve
            # (_set_pce_linearisation)
            lin_gain = cp.Parameter((n_steps * n_rows, n_moves))
            lin_offset = cp.Parameter(n_steps * n_rows)
            lhs = lin_gain @ theta + lin_offset
            built.update(lin_gain=lin_gain, lin_offset=lin_offset)
        else:
            kappa = np.tile(self.constraints.quantile(), n_steps)
            lhs = k_mean_p @ theta + p_mean
            if np.any(kappa > 0):
                dev_expr = cp.reshape(k_dev_p @ theta + p_dev, (n_steps * n_rows, n_dev),
                                      order="C")
                lhs = lhs + cp.multiply(kappa, cp.norm(dev_expr, 2, axis=1))
        cons.append(lhs <= margin + slack)
        built.update(p_mean=p_mean, p_dev=p_dev, slack=slack, margin=margin)
        return self.slack_penalty * cp.sum(slack)

    def solve(self, reference: np.ndarray, warm: np.ndarray | None = None) -> SolveResult:
        """One update: reference (N, n) at t_{k+1..k+N} (N ≥ horizon_now()); returns the plan.

        ``warm``: ``(N', m)`` the previous plan, any length (None or empty: a cold start).
        """
        start = time.perf_counter()
        n_steps = self.horizon_now()
        if self.solver == "dense" and self.constraints is not None:
            return self._dense_constrained(reference, warm, start, n_steps)
        built = self._compiled.get(n_steps)
        if built is not None and "dense" in built and built["dense"].holds():
            return built["dense"].update(reference, warm, start, route="dense")
        reference = np.asarray(reference, dtype=np.float64)[:n_steps]
        mean0, mean_gain, dev0, dev_gain, b = self._affine_moments(n_steps)
        same = built is not None and (
            (built["mean_gain"] is mean_gain and built["dev_gain"] is dev_gain)
            or (_same_gain(built["mean_gain"], mean_gain)
                and _same_gain(built["dev_gain"], dev_gain)))
        route = "dense_rebound"
        if built is not None and not same and "dense" not in built:
            _set_gains(built, n_steps, mean_gain, dev_gain)  # cvxpy: new parameter values
        elif not same:
            built = self._build(n_steps, mean_gain, dev_gain, b)
            self._compiled[n_steps] = built
            self.n_builds += 1
            route = "dense_rebuilt"
        if "dense" in built:
            dense = built["dense"]
            dense.adopt_gain()  # equal up to rounding: the next updates take the fast path
            return dense.update(reference, warm, start, (mean0, dev0), route=route)
        return self._cvxpy_update(built, reference, warm, start, n_steps, mean0, dev0, b)

    def _cvxpy_update(self, built: dict, reference: np.ndarray, warm: np.ndarray | None,
                      start: float, n_steps: int, mean0: np.ndarray, dev0: np.ndarray,
                      b: np.ndarray) -> SolveResult:
        """The cvxpy route of :meth:`solve`: the compiled problem's parameters set from the
        offset's moments μ₀ (N, n), d₀ (N, n_dev, n) and ``reference`` (N, n), solved (the
        ``pce`` rows re-linearised up to ``_PCE_PASSES`` times); B (N·m, K) the blocking."""
        c_mean = (built["scale_mean"] * (mean0 - reference)).reshape(-1)
        c_dev = (built["scale_dev"][:, None, :] * dev0).reshape(-1)
        theta_warm = warm_moves(warm, b.shape[1] // self.m, self.m, self.inputs).reshape(-1)
        built["c_mean"].value = c_mean
        built["c_dev"].value = c_dev
        if self.constraints is not None:
            rows = built["rows"]
            built["p_mean"].value = (mean0 @ rows.T).reshape(-1)
            built["p_dev"].value = np.einsum("qn,ian->iqa", rows, dev0).reshape(-1)
            built["margin"].value = np.tile(
                self.constraints.bounds - self.constraints.error_margin(), n_steps)
        theta = built["theta"]
        theta.value = theta_warm
        problem = built["problem"]
        status = self._cvxpy_passes(built, theta_warm, n_steps)
        if status in ("optimal", "optimal_inaccurate") and theta.value is not None:
            v = moves_to_inputs(self.inputs.clip(theta.value.reshape(-1, self.m)),
                                 self.blocking, n_steps, self.m)
            status = "optimal"
        else:
            logger.warning("QP status %s: applying the shifted previous plan", status)
            v = moves_to_inputs(warm_moves(warm, n_steps, self.m, self.inputs),
                                 MoveBlocking(), n_steps, self.m)
            status = "fallback"
        cost, slack_max = evaluate_plan(self.predictor, self.cost, self.constraints, v, reference)
        return SolveResult(v, cost, status, time.perf_counter() - start, slack_max,
                           int(problem.solver_stats.num_iters or 0)
                           if problem.solver_stats is not None else 0, 0, route="cvxpy")

    def _cvxpy_passes(self, built: dict, theta_warm: np.ndarray, n_steps: int) -> str:
        """Solve the compiled problem from θ_warm (K,), re-linearising the ``pce`` back-off at
        the solution until its weights hold; returns the last cvxpy status."""
        theta, problem = built["theta"], built["problem"]
        status = "error"
        passes = _PCE_PASSES if "lin_gain" in built else 1
        linearised_at = theta_warm
        for _ in range(passes):
            if "lin_gain" in built:
                weights = _set_pce_linearisation(self.constraints, built, linearised_at, n_steps)
            try:
                with warnings.catch_warnings():  # "optimal_inaccurate" is reported as status
                    warnings.simplefilter("ignore", UserWarning)
                    problem.solve(solver=self._cvxpy_solver, warm_start=True)
                status = str(problem.status)
                if status == "optimal_inaccurate":
                    logger.info("QP solve (%s): optimal_inaccurate, plan used",
                                self._cvxpy_solver)
            except Exception as err:  # solver failure: logged, handled by the fallback below
                logger.warning("QP solve failed (%s): %s", self._cvxpy_solver, err)
                status = "error"
            if passes == 1 or status not in ("optimal", "optimal_inaccurate") \
                    or theta.value is None:
                break
            linearised_at = np.asarray(theta.value, dtype=np.float64).copy()
            if np.array_equal(_pce_weights(self.constraints, built, linearised_at, n_steps),
                              weights):
                break  # the back-off's linear weights hold at the solution: exact
        return status


class DenseUpdate:
    """The condensed bound-only QP of one horizon (``solver="dense"``, no chance constraint),
    with everything that does not change between updates precomputed.

    Condensed problem (:mod:`pinnpce.smpc.control.box_qp`): the weighted residuals of eq. smpc_cost
    are r(θ) = A θ + r₀ with A = [A_μ; A_d] (n_res, K) and r₀ = [√(wq)(μ₀ − r);
    √ρ'√(wq) d₀], μ₀ and d₀ the moments of the map's offset, so J = ‖Aθ + r₀‖² + θᵀR_Nθ
    (R_N: R charged at every step the move is applied, as ``evaluate_plan``) and the QP is
    H = 2(AᵀA + R½ᵀR½), g = 2Aᵀr₀. Built once per horizon: A, 2Aᵀ, H with the
    factorisation of every working set the active-set method meets (:class:`BoxQP`), the
    bounds and, where the map is an :class:`~pinnpce.smpc.prediction.predictor.AffineOffsetMap` and
    the ensemble small (the PCE nodes), the matrix E with r₀ = E [vec(offset); vec(r)].
    An update then writes the offset and the reference into a preallocated vector, takes
    three matrix–vector products into preallocated arrays, re-solves the box QP warm-started
    from the shifted previous plan (its working set: the moves it holds at a bound), and
    allocates only the returned plan. Large ensembles (the Monte Carlo baseline) form r₀
    through the moment maps instead.

    Args:
        qp: the controller (its predictor, cost, inputs, blocking, m).
        n_steps: N of this horizon.
        a_mean, a_dev: A_μ (N·n, K), A_d (N·n_dev·n, K); r_half: R½ of the QP's penalty.
        b: move blocking (N·m, K); scale_mean (N, n) √(wq), scale_dev (N, n) √ρ'√(wq).
        lower, upper: bounds of θ (K,).
    """

    #: the explicit E (n_res, N·S·n + N·n) is kept up to this many entries
    MAX_EXPLICIT = 2_000_000

    def __init__(self, qp: QPController, n_steps: int, a_mean: np.ndarray, a_dev: np.ndarray,
                 r_half: np.ndarray, b: np.ndarray, scale_mean: np.ndarray,
                 scale_dev: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.qp = qp
        self.n_steps = n_steps
        self.m = qp.m
        self.lower, self.upper = lower, upper
        self.scale_mean, self.scale_dev = scale_mean, scale_dev
        n_moves = b.shape[1]
        r = qp.cost.input_weights(self.m)
        self.r_applied = np.tile(r, n_moves // self.m) * b.sum(axis=0)  # R × steps per move
        self.move_of_step = np.minimum(np.arange(n_steps), n_moves // self.m - 1)
        n = scale_mean.shape[1]
        self.n_mean_rows = n_steps * n
        self.g = np.empty(n_moves)
        self.theta_sq = np.empty(n_moves)
        self.start = np.empty(n_moves)
        self._r_half, self._b = r_half, b
        self.rebind(a_mean, a_dev, r_half)

    def rebind(self, a_mean: np.ndarray, a_dev: np.ndarray, r_half: np.ndarray) -> None:
        """Take new residual gains and the controller's current map and moments (the
        learning loop's map at new nodes), keeping what depends on the horizon only (bounds,
        scales, R, the work arrays of the same sizes).

        Args:
            a_mean: A_μ (N·n, K); a_dev: A_d (N·n_dev·n, K).
            r_half: R½ (N·m or K, K) of the input penalty.
        """
        qp, n_steps, n = self.qp, self.n_steps, self.scale_mean.shape[1]
        self.map = qp.predictor.map
        self.moments = qp.predictor.moments
        hessian = 2.0 * (a_mean.T @ a_mean + a_dev.T @ a_dev + r_half.T @ r_half)
        symmetric = 0.5 * (hessian + hessian.T)
        if getattr(self, "box", None) is None:
            self.box = BoxQP(symmetric)
        else:
            self.box.set_hessian(symmetric)
        n_res = a_mean.shape[0] + a_dev.shape[0]
        if getattr(self, "a", None) is None or self.a.shape[0] != n_res:
            self.r0, self.resid = np.empty(n_res), np.empty(n_res)
            self.a = np.empty((n_res, a_mean.shape[1]))  # [A_μ; A_d] (n_res, K)
            self.a_t2 = np.empty((a_mean.shape[1], n_res))
        self.a[: a_mean.shape[0]] = a_mean
        self.a[a_mean.shape[0]:] = a_dev
        np.multiply(self.a.T, 2.0, out=self.a_t2)
        self.gain = self.map.input_gain(n_steps) if _offset_map(self.map) else None
        n_off = n_steps * self.map.n_members * n
        if getattr(self, "_n_off", None) != n_off:
            self.z = np.zeros(n_off + n_steps * n)  # [vec(offset); vec(reference)]
            self.offset = self.z[:n_off].reshape(n_steps, self.map.n_members, n)
            self.ref = self.z[n_off:].reshape(n_steps, n)
        # E is formed on the first update that can use it (the fast route): an update
        # rebuilt at new nodes (the learning loop) has the offset's moments already
        self.e: np.ndarray | None = None
        self._explicit = (self.gain is not None
                          and self.a.shape[0] * self.z.size <= self.MAX_EXPLICIT)
        self._n_off, self._n = n_off, n

    def _explicit_residual_map(self, n_off: int, n: int) -> np.ndarray:
        """E (n_res, N·S·n + N·n) with r₀ = E z, from the moment maps applied to unit offsets."""
        unit = np.eye(n_off).reshape(n_off, *self.offset.shape)
        mean_rows = (self.scale_mean * self.moments.mean(unit)).reshape(n_off, -1).T
        dev_rows = (self.scale_dev[:, None, :] * self.moments.deviations(unit)).reshape(
            n_off, -1).T
        ref_cols = np.zeros((self.a.shape[0], self.ref.size))
        ref_cols[: self.n_mean_rows] = -np.diag(self.scale_mean.reshape(-1))
        return np.ascontiguousarray(np.hstack([np.vstack([mean_rows, dev_rows]), ref_cols]))

    def keeps(self, b: np.ndarray, scale_mean: np.ndarray, lower: np.ndarray) -> bool:
        """Whether this update's horizon data are the given ones (the same objects).

        Args:
            b: the blocking B (N·m, K); scale_mean: √(w q) (N, n); lower: the bounds (K,).
        """
        return self._b is b and self.scale_mean is scale_mean and self.lower is lower

    def holds(self) -> bool:
        """Whether the precomputed data still hold without recomputing the gain: the map
        hands out the same gain array and the controller the same map and moment map."""
        predictor = self.qp.predictor
        return (self.gain is not None and predictor.moments is self.moments
                and predictor.map is self.map and self.map.input_gain(self.n_steps) is self.gain)

    def adopt_gain(self) -> None:
        """Take the map's current gain as this one's (the caller found it equal up to
        rounding to the gain the update was built from)."""
        if self.gain is not None:
            self.gain = self.map.input_gain(self.n_steps)

    def update(self, reference: np.ndarray, warm: np.ndarray | None, start: float,
               moments0: tuple[np.ndarray, np.ndarray] | None = None, *, route: str
               ) -> SolveResult:
        """One update (the class docstring); ``moments0`` = (μ₀ (N, n), d₀ (N, n_dev, n)) of
        the offset where the caller has them (a map without ``affine_offset``); ``route``
        the :attr:`~pinnpce.smpc.control.controller.SolveResult.route` it reports.

        ``reference``: ``(N', n)``, N' ≥ N at t_{k+1..}; ``warm``: ``(N'', m)`` the previous
        plan, any length (None or empty: a cold start).
        """
        qp, n_steps = self.qp, self.n_steps
        np.copyto(self.ref, np.asarray(reference, dtype=np.float64)[:n_steps])
        if moments0 is None and self.e is None and self._explicit:
            self.e = self._explicit_residual_map(self._n_off, self._n)
        if moments0 is None and self.e is not None:
            self.map.affine_offset(n_steps, self.offset)
            np.dot(self.e, self.z, out=self.r0)
        else:
            if moments0 is None:
                self.map.affine_offset(n_steps, self.offset)
                moments0 = (self.moments.mean(self.offset), self.moments.deviations(self.offset))
            mean0, dev0 = moments0
            self.r0[: self.n_mean_rows] = (self.scale_mean * (mean0 - self.ref)).reshape(-1)
            self.r0[self.n_mean_rows:] = (self.scale_dev[:, None, :] * dev0).reshape(-1)
        np.dot(self.a_t2, self.r0, out=self.g)
        res = self.box.solve(self.g, self.lower, self.upper, self._warm_start(warm))
        if res.converged:
            theta = res.x
            v = theta.reshape(-1, self.m)[self.move_of_step]
            np.dot(self.a, theta, out=self.resid)
            self.resid += self.r0
            np.multiply(theta, theta, out=self.theta_sq)
            cost = float(self.resid @ self.resid) + float(self.r_applied @ self.theta_sq)
            status = "optimal"
        else:
            logger.warning("dense QP: active set not settled in %d iterations: applying the "
                           "shifted previous plan", res.iterations)
            v = moves_to_inputs(warm_moves(warm, n_steps, self.m, qp.inputs), MoveBlocking(),
                                n_steps, self.m)
            cost = evaluate_plan(qp.predictor, qp.cost, None, v, self.ref)[0]
            status = "fallback"
        return SolveResult(v, cost, status, time.perf_counter() - start, 0.0, res.iterations, 0,
                           route=route)

    def _warm_start(self, warm: np.ndarray | None) -> np.ndarray | None:
        """θ₀ (K,): the warm plan's first moves, padded with its last one (clipped by BoxQP)."""
        if warm is None or not len(warm):
            return None
        plan = np.asarray(warm, dtype=np.float64).reshape(-1, self.m)
        moves = self.start.reshape(-1, self.m)
        n = min(len(moves), len(plan))
        moves[:n] = plan[:n]
        moves[n:] = plan[n - 1]
        return self.start


#: whether a map type is an AffineOffsetMap (the runtime protocol check, once per type)
_OFFSET_MAP_TYPES: dict[type, bool] = {}


def _offset_map(step_map: object) -> bool:
    """``isinstance(step_map, AffineOffsetMap)``, remembered per type (the protocol's check
    looks every member up: a few microseconds an update)."""
    kind = type(step_map)
    found = _OFFSET_MAP_TYPES.get(kind)
    if found is None:
        found = _OFFSET_MAP_TYPES[kind] = isinstance(step_map, AffineOffsetMap)
    return found


def _affine_sqp_model(qp: QPController, reference: np.ndarray, n_steps: int
                      ) -> tuple[AffineMomentsModel, np.ndarray]:
    """(the SQP model of the update, B (N·m, K)): the affine moments and the QP of H = 2AᵀA,
    kept while the map hands out the same read-only gains; ``reference`` (N, n)."""
    mean0, mean_gain, dev0, dev_gain, b = qp._affine_moments(n_steps)
    r_half = qp._horizon_data(n_steps, mean_gain.shape[1], b).r_half  # (the model forms A)
    assert qp.constraints is not None
    cached = qp._dense_sqp.get(n_steps)
    hold = cached is not None and cached[0] is mean_gain and cached[1] is dev_gain
    qp_obj = cached[2] if hold else None  # None: set below from the model's H
    if isinstance(qp_obj, DaqpQP):  # a DAQP workspace per update: the plan is the data's only
        qp_obj = qp_obj.fresh()
    model = AffineMomentsModel(mean0, mean_gain, dev0, dev_gain, qp_obj, qp.cost, reference,
                               r_half, qp.constraints)
    if not hold:
        model.qp = condensed_qp(model.hessian(), qp.qp_backend)
        if not mean_gain.flags.writeable and not dev_gain.flags.writeable:
            qp._dense_sqp[n_steps] = (mean_gain, dev_gain, model.qp)
    return model, b


def _moved_working_set(qp: QPController, now: int, n_rows: int, k: int, blocked: bool
                       ) -> np.ndarray | None:
    """The last dense constrained update's working set moved on to time index ``now``
    (:func:`~pinnpce.smpc.control.sqp.shift_working_set`; p = ``n_rows``, K = ``k``) ->
    (|W|,), or None without one."""
    if qp._dense_ws is None or now < qp._dense_ws[0]:
        return None
    assert qp.constraints is not None
    then, rows_then, k_then, ws = qp._dense_ws
    return shift_working_set(ws, rows_then, k_then, n_rows, k,
                             (now - then) * qp.constraints.n_rows,
                             0 if blocked else (now - then) * qp.m)


def _dense_constrained_update(qp: QPController, reference: np.ndarray,
                              warm: np.ndarray | None, start: float, n_steps: int
                              ) -> SolveResult:
    """The chance-constrained update of ``qp_solver: dense`` (see
    :meth:`QPController._dense_constrained`)."""
    reference = np.asarray(reference, dtype=np.float64)[:n_steps]
    model, b = _affine_sqp_model(qp, reference, n_steps)
    constraints = qp.constraints
    assert constraints is not None
    n_moves = b.shape[1] // qp.m
    theta0 = warm_moves(warm, n_moves, qp.m, qp.inputs).reshape(-1)
    fixed = qp._horizon_data(n_steps, reference.shape[1], b)
    lower, upper = fixed.lower, fixed.upper
    n_rows, now = n_steps * constraints.n_rows, int(qp.predictor.map.time_index)
    working_set = _moved_working_set(qp, now, n_rows, theta0.size, n_moves < n_steps)
    try:
        res = sqp_solve(model, theta0, lower, upper, penalty=qp.slack_penalty,
                        tol=_DENSE_SQP_TOL, max_iter=_DENSE_SQP_MAX_ITER,
                        working_set=working_set)
    except (ValueError, np.linalg.LinAlgError) as err:
        logger.warning("dense constrained QP failed (%s): applying the shifted previous plan",
                       err)
        res = None
    if res is not None and np.all(np.isfinite(res.x)):
        qp._dense_ws = (now, n_rows, theta0.size, res.working_set)
        v = moves_to_inputs(qp.inputs.clip(res.x.reshape(-1, qp.m)), qp.blocking, n_steps,
                            qp.m)
        status = "softened" if res.infeasible else "optimal" if res.success else \
            f"stopped: {res.message}"
        if res.softened:
            logger.info("dense QP at k = %d: %d QP(s) infeasible, solved in soft form", now,
                        res.softened)
    else:
        v = moves_to_inputs(warm_moves(warm, n_steps, qp.m, qp.inputs), MoveBlocking(),
                            n_steps, qp.m)
        status = "fallback"
    if status != "fallback" and not qp.per_move_penalty:  # the SQP's J and max g at the plan
        assert res is not None
        cost, slack_max = res.fun, res.max_violation
    else:
        cost, slack_max = evaluate_plan(qp.predictor, qp.cost, constraints, v, reference)
    return SolveResult(v, cost, status, time.perf_counter() - start, slack_max,
                       res.nit if res is not None else 0, 0,
                       res.softened if res is not None else 0, route="dense_sqp")


#: SQP passes and stopping tolerance of the dense constrained update (the QP is exact for
#: linear rows: the first pass solves it, the second confirms the back-off's weights)
_DENSE_SQP_MAX_ITER = 20
_DENSE_SQP_TOL = 1e-12


def _set_gains(built: dict, n_steps: int, mean_gain: np.ndarray, dev_gain: np.ndarray,
               a_mean: np.ndarray | None = None, a_dev: np.ndarray | None = None) -> None:
    """The cvxpy problem's gain parameters from mean/deviation gains (N, n, K), (N, n_dev, n, K).

    A_μ = (w q)^½ ⊙ mean_gain, A_d = (ρ' w q)^½ ⊙ dev_gain (the cost's scaling,
    ``scale_mean``/``scale_dev``), and with a constraint C mean_gain, C dev_gain.
    """
    n_moves = mean_gain.shape[-1]
    if a_mean is None:
        a_mean = (built["scale_mean"][:, :, None] * mean_gain).reshape(-1, n_moves)
        a_dev = (built["scale_dev"][:, None, :, None] * dev_gain).reshape(-1, n_moves)
    built["a_mean"].value = a_mean
    built["a_dev"].value = a_dev
    built["mean_gain"], built["dev_gain"] = mean_gain, dev_gain
    if "rows" in built:
        rows = built["rows"]
        k_mean = np.einsum("qn,ink->iqk", rows, mean_gain)
        k_dev = np.einsum("qn,iank->iqak", rows, dev_gain)
        built["k_mean_p"].value = k_mean.reshape(-1, n_moves)
        built["k_dev_p"].value = k_dev.reshape(-1, n_moves)
        built["k_mean"], built["k_dev"] = k_mean.reshape(-1, n_moves), k_dev


#: re-linearisations of the ``pce`` back-off per update (the weights w of m = wᵀ(C d) are
#: taken at the warm plan, then at the solution until they stop changing)
_PCE_PASSES = 3


def _pce_weights(constraints: ChanceConstraints, built: dict, theta: np.ndarray,
                 n_steps: int) -> np.ndarray:
    """w (N, n_dev, q) = ∂m/∂(C d) of the ``pce`` back-off at the plan θ (K,)."""
    row_dev = np.einsum("iqak,k->iqa", built["k_dev"], theta) + built["p_dev"].value.reshape(
        built["k_dev"].shape[:3])
    return constraints.backoff(np.moveaxis(row_dev, 1, 2)).d_margin


def _set_pce_linearisation(constraints: ChanceConstraints, built: dict, theta: np.ndarray,
                           n_steps: int) -> np.ndarray:
    """Fix the linear constraint C μ(θ) + wᵀ C d(θ) ≤ margin at the weights w of θ; returns w.

    The ``pce`` margin m(d) is positively homogeneous, m(d) = wᵀd with w = ∂m/∂d constant
    on each piece (:func:`pinnpce.smpc.control.chance_quantile.pce_quantile`), so with w fixed the
    tightened row is affine in θ: gain k_mean + Σ_α w_α k_dev,α, offset p_mean + Σ_α w_α p_dev,α.
    """
    weights = _pce_weights(constraints, built, theta, n_steps)        # (N, n_dev, q)
    w = np.moveaxis(weights, 1, 2)                                     # (N, q, n_dev)
    k_dev = built["k_dev"]                                             # (N, q, n_dev, K)
    n_rows = k_dev.shape[1]
    gain = built["k_mean"].reshape(n_steps, n_rows, -1) + np.einsum("iqa,iqak->iqk", w, k_dev)
    p_dev = built["p_dev"].value.reshape(k_dev.shape[:3])
    offset = built["p_mean"].value.reshape(n_steps, n_rows) + np.einsum("iqa,iqa->iq", w, p_dev)
    built["lin_gain"].value = gain.reshape(n_steps * n_rows, -1)
    built["lin_offset"].value = offset.reshape(-1)
    return weights


def _same_gain(compiled: np.ndarray, current: np.ndarray) -> bool:
    """Whether a compiled problem's gain matrix still holds, up to rounding.

    Maps whose gain is not one cached array recompute it every update; numpy's SIMD
    reductions can round the same sum differently depending on memory alignment, so
    bitwise equality would rebuild
    (and re-canonicalise, ~0.1 s) problems whose data has not changed.
    """
    if compiled.shape != current.shape:
        return False
    if not compiled.size:
        return True
    scale = max(float(np.abs(compiled).max()), 1e-300)
    return bool(np.abs(compiled - current).max() <= 1e-12 * scale)
