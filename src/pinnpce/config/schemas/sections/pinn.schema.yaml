# <case>.pinn: network, collocation, loss weights and optimiser of the parametric PINN
# (read by the train stage only; pinnpce.pinn.config.PinnConfig holds the same defaults).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  hidden:
    type: array
    items: {type: integer, minimum: 1}
    minItems: 1
    default: [60, 60, 40]
    description: hidden-layer widths of the MLP (paper - Burgers 60-60-40, KdV 64-64-48, NS 5x128)
  activation:
    type: string
    enum: [tanh, silu, sin]
    default: tanh
    description: activation of every hidden layer (paper - tanh for Burgers and NS, SiLU for KdV)
  fourier_modes:
    type: integer
    minimum: 1
    default: 8
    description: K, modes cos/sin(2 pi k s / L), k = 1..K, per space coordinate in the periodic embedding (bc - fourier)
  bc:
    type: string
    enum: [fourier, penalty]
    default: fourier
    description: fourier = exact periodicity through the embedding (L_BC = 0); penalty = the paper's loss matching u and its x-derivatives at x = 0 and x = L (eq. pinn_8)
  derivatives:
    type: string
    enum: [taylor, autograd]
    default: taylor
    description: how residual derivatives are computed - forward-mode Taylor propagation (fast) or nested autograd (reference); equal to round-off; the LM phase (lm_steps) always uses the Taylor jets (its Jacobian is built under torch.func.vmap)
  dtype:
    type: string
    enum: [float32, float64]
    default: float32
    description: training precision (evaluation for the PCE is always float64)
  scale_outputs:
    type: boolean
    default: true
    description: multiply each network output by the RMS of its initial condition (at the centre of the xi support), so O(1) network outputs have the size of the solution
  ic:
    type: string
    enum: [soft, hard]
    default: hard
    description: hard (default; measured better than soft on Burgers and KdV, see config/ablations/ic_soft.yaml) = w = w_0(x; xi) + phi(t) N(x, t, xi) with phi(0) = 0 for the IC components, w_0 an exact Fourier series of the initial condition (Chebyshev-interpolated in xi when it depends on nu), so the IC holds exactly and L_IC vanishes; soft = the paper's initial-condition penalty L_IC (eq. pinn_7, weight lambda_ic)
  ic_time:
    type: string
    enum: [linear, exp]
    default: linear
    description: phi(t) of the hard IC - linear = t/T, exp = 1 - exp(-t/(ic_time_scale T))
  ic_time_scale:
    type: number
    exclusiveMinimum: 0
    default: 0.1
    description: s in phi(t) = 1 - exp(-t/(s T)) (ic_time - exp only), a fraction of the horizon T
  ic_xi_points:
    type: integer
    minimum: 1
    default: 24
    description: Chebyshev points per uncertain parameter interpolating the Fourier coefficients of an initial condition that depends on it (hard IC; with M > 1 a tensor interpolant, a parameter the IC does not depend on keeps one point, at most 4096 points in all; Burgers 24 -> 6e-15 relative, 16 -> 4e-10; Burgers M = 2 needs >= 32); a fit worse than 1e-10 is refused
  pce_output:
    type: integer
    minimum: 0
    default: 0
    description: "P > 0 - PCE-structured output N = sum_k s r^k c_k(x, t) psi_k(xi), k = 0..P (the MLP sees x, t only), with the Gauss-projected (stochastic-Galerkin) PDE loss - each interior point at Q = ceil((3P+2)/2) Gauss nodes in xi, batch_interior // Q points a step; 0 = off (xi is a network input, plain loss). Not combinable with causal_bins"
  pce_output_ratio:
    type: number
    minimum: 0
    default: 0.0
    description: r, the output scale of coefficient k is s r^k; 0 = estimate r = |nu(1) - nu(0)| T RMS(Laplacian w_0)/RMS(w_0) (Taylor-Green - 0.02) (pce_output > 0)
  pce_balance:
    type: number
    minimum: 0
    default: 1.5
    description: b, the projected residual R_k is weighted r^(-b k) (b = 2 - each chaos component counts relative to its size; 0 = the plain Gauss mean of R^2). NS measured - b 0 std 0.86-0.93, b 1.5 std 0.040 mean u 2.4e-3, b 2 std 0.041 mean u 3.3e-3 (pce_output > 0)
  n_interior:
    type: integer
    minimum: 1
    default: 8000
    description: N_q, interior collocation points per quadrature node in the pool (Latin hypercube over x, t and xi)
  n_ic:
    type: integer
    minimum: 1
    default: 120
    description: N_IC, initial-condition points (t = 0) per quadrature node in the pool
  n_bc:
    type: integer
    minimum: 0
    default: 120
    description: N_BC, paired boundary points per quadrature node in the pool (used by bc - penalty only)
  xi_sampling:
    type: string
    enum: [mixed, nodes]
    default: mixed
    description: mixed = node_fraction of the points at the Gauss nodes, the rest with xi drawn over the whole support; nodes = the paper's nodes-only training
  node_fraction:
    type: number
    minimum: 0
    maximum: 1
    default: 0.5
    description: share of collocation points placed at the Gauss nodes when xi_sampling is mixed
  batch_interior:
    type: integer
    minimum: 1
    default: 2048
    description: interior points per optimiser step, drawn uniformly with replacement from the pool each step
  batch_ic:
    type: integer
    minimum: 1
    default: 512
    description: initial-condition points per optimiser step
  batch_bc:
    type: integer
    minimum: 0
    default: 256
    description: boundary point pairs per optimiser step (bc - penalty only)
  lambda_pde:
    type: number
    minimum: 0
    default: 1.0
    description: fixed weight of the residual loss L_PDE in eq. loss_terms
  lambda_ic:
    type: number
    minimum: 0
    default: 1.0
    description: fixed weight of the initial-condition loss L_IC in eq. loss_terms
  lambda_bc:
    type: number
    minimum: 0
    default: 1.0
    description: fixed weight of the boundary loss L_BC in eq. loss_terms (bc - penalty only)
  causal_bins:
    type: integer
    minimum: 0
    default: 0
    description: causal weighting of L_PDE (Wang, Sankaran and Perdikaris 2022) over this many time bins, w_i = exp(-causal_eps x the residual loss of the earlier bins); 0 = off (the paper's plain mean)
  causal_eps:
    type: number
    minimum: 0
    default: 1.0
    description: epsilon of the causal weights (causal_bins > 0), in units of 1/L_PDE
  optimizer:
    type: string
    enum: [adam, adamw]
    default: adamw
    description: first-order optimiser (paper - AdamW)
  lr:
    type: number
    exclusiveMinimum: 0
    default: 0.001
    description: initial learning rate
  lr_min:
    type: number
    minimum: 0
    default: 1.0e-5
    description: final learning rate of the cosine schedule
  weight_decay:
    type: number
    minimum: 0
    default: 0.0
    description: decoupled weight decay of AdamW (coupled L2 for Adam)
  schedule:
    type: string
    enum: [cosine, constant]
    default: cosine
    description: learning-rate schedule over the steps (paper - cosine annealing)
  steps:
    type: integer
    minimum: 1
    default: 3000
    description: optimiser steps (one mini-batch each)
  lbfgs_steps:
    type: integer
    minimum: 0
    default: 0
    description: iterations of an optional L-BFGS polish on one fixed batch after the first-order steps (0 = none)
  lbfgs_batch:
    type: integer
    minimum: 1
    default: 8192
    description: interior points of the fixed L-BFGS batch
  lbfgs_dtype:
    type: string
    enum: [float32, float64]
    default: float32
    description: precision of the L-BFGS polish (float64 - the model and pool are cast up first)
  lm_steps:
    type: integer
    minimum: 0
    default: 0
    description: "Levenberg-Marquardt (damped Gauss-Newton) steps after the first-order steps (pinnpce.pinn.second_order), each on a fresh batch of lm_batch interior points - delta = -J^T (J J^T + mu I)^-1 r on the residual vector r with |r|^2 = the weighted loss (Cholesky in float64), mu adapted by the gain ratio (Nielsen); 0 = none"
  lm_batch:
    type: integer
    minimum: 1
    default: 1024
    description: interior points per LM step (with pce_output each is evaluated at the Q Gauss nodes, lm_batch // Q points); the step costs about lm_batch^2 x (number of weights) flops
  lm_damping:
    type: number
    exclusiveMinimum: 0
    default: 1.0e-3
    description: initial LM damping mu relative to the mean diagonal of the first Gram matrix J J^T
  lm_dtype:
    type: string
    enum: [float32, float64]
    default: float32
    description: precision of the network in the LM phase (float64 - the model and pool are cast up first); the linear solve is always float64
  lm_average:
    type: number
    minimum: 0
    exclusiveMaximum: 1
    default: 0.0
    description: beta of the exponential moving average of the LM iterates, theta_avg = beta theta_avg + (1 - beta) theta_k, which the phase hands on (and validates) instead of its last iterate; each LM step fits its own batch, so consecutive iterates fluctuate; 0 = the last iterate
  lm_val_every:
    type: integer
    minimum: 1
    default: 10
    description: LM steps between validation errors (and progress lines in the log)
  lm_checkpoint_every:
    type: integer
    minimum: 1
    default: 10
    description: LM steps between checkpoints (checkpoint.pt); a rerun resumes inside the LM phase
  log_every:
    type: integer
    minimum: 1
    default: 50
    description: steps between entries of the training log (loss terms, learning rate, wall time)
  val_every:
    type: integer
    minimum: 1
    default: 250
    description: steps between validation errors (max over the Gauss nodes of the relative L2 error over space-time against the reference)
  val_nx:
    type: integer
    minimum: 2
    default: 64
    description: validation grid points per space dimension (periodic, no endpoint)
  val_nt:
    type: integer
    minimum: 2
    default: 21
    description: validation grid times, linspace(0, T, val_nt)
  patience:
    type: integer
    minimum: 0
    default: 0
    description: early stopping after this many validations without a 0.1 % improvement, keeping the best weights (0 = off)
  checkpoint_every:
    type: integer
    minimum: 1
    default: 500
    description: steps between checkpoints (checkpoint.pt beside the model); a rerun resumes from the last one
  time_limit_seconds:
    type: number
    minimum: 0
    default: 0
    description: stop the first-order phase after this wall time in seconds (0 = no limit)
additionalProperties: false
