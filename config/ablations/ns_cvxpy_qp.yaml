# Ablation: the Navier-Stokes SMPC updates with input bounds only (the paper's controlled loop)
# solved by cvxpy/CLARABEL on the uncondensed least-squares form (smpc.qp_solver: CLARABEL)
# instead of the default smpc.qp_solver: dense, the condensed K = N_c = 5 variable QP solved
# by a numpy primal active-set method (pinnpce.smpc.control.box_qp). Updates with the chance
# constraint use CLARABEL in both. The Monte Carlo baseline uses the same solver as the
# PCE-SMPC, so this ablation also shows how much of the per-update "speedup" is cvxpy
# overhead on the baseline's 1.5e5-row problem rather than PCE vs Monte Carlo: condensed, the
# 10^4-sample QP costs one matrix-vector product with the 1.5e5 x 5 deviation map per update.
# Same plans to 1e-6 (tests/smpc/test_closed_loop.py::test_dense_qp_equals_clarabel; the
# active-set point is the exact minimiser, CLARABEL stops at its tolerance).
# Measured (benchmarks/smpc_bench.py --cases ns --smpc '{"qp_solver": "CLARABEL"}', exact
# node fields, 1 thread, quiet machine): PCE-SMPC update 1.53 ms, MC (a) 789 ms (515x);
# with the default dense: 0.18 ms and 5.75 ms (31.6x).
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/ns_cvxpy_qp.yaml
run: ns_cvxpy_qp
ns:
  smpc: {qp_solver: CLARABEL}
