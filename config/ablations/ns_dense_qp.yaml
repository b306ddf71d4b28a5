# Ablation: the Navier-Stokes SMPC updates (input bounds only: the paper's controlled loop)
# solved as the condensed K = N_c = 5 variable QP by a numpy active-set method
# (smpc.qp_solver: dense, pinnpce.smpc.box_qp) instead of cvxpy/CLARABEL on the
# uncondensed least-squares form. Updates with the chance constraint still use CLARABEL.
# The Monte Carlo baseline uses the same solver, so this is also the honest, faster baseline:
# its 10^4-sample QP condenses to the same 5 x 5 problem (one matrix-vector product with the
# 1.5e5 x 5 deviation map per update instead of a 1.5e5-row conic solve).
# Same plans as CLARABEL to 1e-6 (tests/smpc/test_closed_loop.py::test_dense_qp_equals_clarabel;
# the active-set point is the exact minimiser, CLARABEL stops at its tolerance).
# Measured figures: see the closing note of issue 8 (benchmarks/smpc_bench.py --cases ns
# --smpc '{"qp_solver": "dense"}').
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/ns_dense_qp.yaml
ns:
  smpc: {qp_solver: dense}
