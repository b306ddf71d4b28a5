"""Training of the parametric PINN: the loss eq. loss_terms, optimiser, checkpoints, guard, log.

Loss (eq. loss_terms, fixed weights from the config):

    J(θ) = (1/N_s) Σ_j [λ_PDE L_PDE^(j) + λ_IC L_IC^(j) + λ_BC L_BC^(j)],

with L_PDE the mean squared residual (eq. pinn_6; summed over the equations
of a system), L_IC the mean squared initial-condition misfit (eq. pinn_7;
summed over ``case.ic_components``) and L_BC (eq. pinn_8) the periodic
penalty w(0) = w(L) on the value and the normal derivatives up to one below
the highest spatial order of the residual (``bc: penalty`` only; with the
Fourier embedding periodicity is exact and L_BC ≡ 0). With ``ic: hard``
L_IC ≡ 0 up to round-off (:mod:`pinnpce.pinn.network`); with ``causal_bins``
> 0 L_PDE is the causally weighted residual of :func:`_causal_residual_loss`;
with ``pce_output`` > 0 it is the Gauss-projected residual of
:func:`pinnpce.pinn.pce_output.projected_residual_loss` (batch_interior // Q
points, each at the Q Gauss nodes in ξ).
The realisation average is the mean over mini-batches drawn uniformly from
pools that hold equal point counts per node (:mod:`pinnpce.pinn.collocation`);
points with ξ between the nodes (``xi_sampling: mixed``) extend it to the
whole support.

Optimiser, in phases (:data:`PHASES`, recorded per log row as ``phase``):

1. first order: Adam or AdamW with cosine annealing to ``lr_min`` over ``steps``
   mini-batch steps (the paper: AdamW + cosine, 6000 epochs for Burgers);
2. ``lm_steps`` > 0: Levenberg–Marquardt (damped Gauss–Newton) on the residual
   vector of eq. loss_terms, a fresh batch of ``lm_batch`` interior points each step
   (:mod:`pinnpce.pinn.second_order`, :mod:`pinnpce.pinn.residual_rows`), in ``lm_dtype``;
3. ``lbfgs_steps`` > 0: an L-BFGS polish on a fixed batch (in float64 with
   ``lbfgs_dtype: float64``).

Checkpoints (model, optimiser, scheduler, batch RNGs, log, step, phase, LM state)
every ``checkpoint_every`` first-order steps, on entering the LM phase and every
``lm_checkpoint_every`` LM steps make a killed run resume to the same result as an
uninterrupted one (the L-BFGS polish is deterministic and reruns from the last
checkpoint).

:func:`train` is ``Trainer(...).run()``: :class:`Trainer` holds the run's state as
attributes and runs each phase in one method (:meth:`Trainer.run_first_order`,
:meth:`Trainer.run_lm`, :meth:`Trainer.run_lbfgs`).
"""

from __future__ import annotations

import io
import json
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pinnpce.io import write_artifact, write_bytes
from pinnpce.pdes.base import PDECase, periodic_grid
from pinnpce.pinn.collocation import CollocationPools, build_pools
from pinnpce.pinn.config import PinnConfig
from pinnpce.pinn.derivatives import compute_derivatives
from pinnpce.pinn.initial import fit_initial_condition
from pinnpce.pinn.loss_parts import periodic_face_derivatives, projected_loss_quadrature
from pinnpce.pinn.network import NetworkConfig, ParametricMLP
from pinnpce.pinn.pce_output import (
    estimate_ratio,
    expand_to_nodes,
    projected_residual_loss,
)
from pinnpce.pinn.residual_rows import residual_system
from pinnpce.pinn.second_order import LevenbergMarquardt, LMSettings, run_lm_phase
from pinnpce.pinn.xi_rules import residual_at_points, xi_parameters
from pinnpce.progress import Progress, format_seconds

__all__ = [
    "TrainingDivergedError", "ValidationSet", "TrainResult", "make_network", "resolve_device",
    "loss_terms", "train", "Trainer", "write_train_log", "checkpoint_path_for",
]

LOSS_TERMS = ("loss_pde", "loss_ic", "loss_bc")
#: Training phases in order; the log's ``phase``/``val_phase`` hold the index.
PHASES = ("first_order", "lm", "lbfgs")
#: Per logged step (``phase``: index into PHASES; ``lr`` NaN outside the first-order phase,
#: ``damping`` the LM damping μ, NaN outside the LM phase).
LOG_ROW_KEYS = ("step", "loss", *LOSS_TERMS, "lr", "damping", "phase", "wall_seconds",
                "cpu_seconds")
#: Per validation.
LOG_VAL_KEYS = ("val_step", "val_rel_l2", "val_wall_seconds", "val_cpu_seconds", "val_phase")
LOGGER = logging.getLogger("pinnpce.train")
_FIRST_ORDER_LABEL = {"adam": "Adam", "adamw": "AdamW"}


class TrainingDivergedError(FloatingPointError):
    """A loss term became NaN or Inf (the message names the term, the step and the fix)."""


@dataclass(frozen=True)
class ValidationSet:
    """Reference values at independent points, for the validation error.

    Attributes:
        inputs: ``(N, n_space + 1 + M)`` points ``[x, (y), t, ξ_1..ξ_M]``.
        targets: ``(N, len(component_index))`` reference values.
        component_index: which network outputs are compared (NS: u, v; the
            pressure is only defined up to a constant).
        node_id: ``(N,)`` int, the quadrature node each point belongs to.
    """

    inputs: np.ndarray
    targets: np.ndarray
    component_index: tuple[int, ...]
    node_id: np.ndarray

    def relative_l2(self, model: ParametricMLP, chunk: int = 65536) -> float:
        """max_j ‖w − ŵ‖ / ‖w‖ over the points of node j (discrete L²(D), relative E_p)."""
        param = next(model.parameters())
        with torch.no_grad():
            preds = [
                model(torch.as_tensor(self.inputs[i : i + chunk], dtype=param.dtype,
                                      device=param.device)).double().cpu().numpy()
                for i in range(0, len(self.inputs), chunk)
            ]
        pred = np.concatenate(preds)[:, list(self.component_index)]
        err2 = np.bincount(self.node_id, weights=((pred - self.targets) ** 2).sum(axis=1))
        ref2 = np.bincount(self.node_id, weights=(self.targets**2).sum(axis=1))
        return float(np.max(np.sqrt(err2 / np.maximum(ref2, 1e-300))))


@dataclass
class TrainResult:
    """What :func:`train` returns.

    Attributes:
        model: the trained network (on the training device and dtype).
        log: arrays of the ``train_log`` artifact (INTERFACES.md).
        train_seconds: wall time of all runs together (resumed runs add up).
        final_losses: the last logged loss terms.
        val_rel_l2: the last validation error (NaN without a validation set).
        stop_reason: ``"steps"``, ``"early_stopping"`` or ``"time_limit"``.
    """

    model: ParametricMLP
    log: dict[str, np.ndarray]
    train_seconds: float
    final_losses: dict[str, float]
    val_rel_l2: float
    stop_reason: str
    resumed_from_step: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def resolve_device(device: str) -> torch.device:
    """``auto`` → CUDA when present, else CPU; ``cpu``/``cuda`` as given."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device not in ("cpu", "cuda"):
        raise ValueError(f"device: {device!r} is not one of ('auto', 'cpu', 'cuda')")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: cuda requested but torch sees no CUDA device; use auto or cpu")
    return torch.device(device)


def make_network(case: PDECase, cfg: PinnConfig) -> ParametricMLP:
    """The network for ``case`` with the architecture of ``cfg`` (float32, CPU)."""
    # ξ enters the network divided by 1 (bounded ξ) or by 3 std(ξ) (3 for Hermite)
    parameter = case.parameter
    xi_scale = 1.0 if parameter.bounded else 3.0 * parameter.standard_std
    further = xi_parameters(case)[1:]  # M > 1: ξ_2..ξ_M, scaled the same way
    xi_extra: dict[str, Any] = {"n_xi": 1 + len(further), "xi_scales": tuple(
        1.0 if p.bounded else 3.0 * p.standard_std for p in further)} if further else {}
    series = None
    ic_extra: dict[str, Any] = {}
    if cfg.ic == "hard":
        series = fit_initial_condition(case, xi_points=cfg.ic_xi_points)
        ic_extra = {"ic_index": tuple(case.components.index(c) for c in case.ic_components),
                    "ic_table_shape": tuple(int(v) for v in series.coef_re.shape)}
    net_cfg = NetworkConfig(
        lengths=tuple(float(v) for v in case.lengths), T=float(case.T),
        n_outputs=len(case.components), hidden=tuple(cfg.hidden), activation=cfg.activation,
        fourier_modes=cfg.fourier_modes, bc=cfg.bc, xi_scale=xi_scale,
        output_scale=initial_condition_scale(case) if cfg.scale_outputs else (),
        ic=cfg.ic, ic_time=cfg.ic_time, ic_time_scale=cfg.ic_time_scale, **ic_extra,
        **xi_extra,
    )
    if cfg.pce_output:  # PCE-structured output (pinnpce.pinn.pce_output)
        ratio = cfg.pce_output_ratio or estimate_ratio(case)
        net_cfg = replace(net_cfg, pce_order=int(cfg.pce_output), pce_ratio=float(ratio),
                          pce_family=case.parameter.pce_family)
    model = ParametricMLP(net_cfg)
    if series is not None:
        model.set_initial_condition(series)
    return model


def initial_condition_scale(case: PDECase, n: int = 64) -> tuple[float, ...]:
    """Per output component: RMS of w_0 over an ``n``^d periodic grid at ξ = 0 (every ξ_k).

    Components without an initial condition (the NS pressure) get the largest
    of the others. Used as the network's ``output_scale``.
    """
    grids = np.meshgrid(*(periodic_grid(length, n) for length in case.lengths), indexing="ij")
    further = {p.name: p.from_standard(0.0) for p in xi_parameters(case)[1:]}  # M > 1
    w0 = case.initial_condition(*grids, nu=case.parameter.from_standard(0.0), **further)
    rms = {c: float(np.sqrt(np.mean(np.square(w0[c])))) for c in case.ic_components}
    if not all(np.isfinite(v) for v in rms.values()):
        raise ValueError(f"case {case.name!r}: the initial condition is not finite ({rms}); "
                         "fix it or set pinn.scale_outputs: false")
    top = max(rms.values())
    return tuple(rms.get(c, top) if rms.get(c, 0.0) > 0 else top for c in case.components)


def loss_terms(
    model: ParametricMLP,
    case: PDECase,
    cfg: PinnConfig,
    interior: torch.Tensor,
    ic: torch.Tensor,
    ic_targets: torch.Tensor,
    bc_low: torch.Tensor | None = None,
    bc_high: torch.Tensor | None = None,
    bc_face: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The three terms of eq. loss_terms on one mini-batch (unweighted).

    interior ``(B_q, d)``, ic ``(B_ic, d)``, ic_targets ``(B_ic, n_ic_comp)``,
    bc_low/bc_high ``(B_bc, d)`` paired face points, bc_face ``(B_bc,)``.

    Returns:
        ``{"loss_pde", "loss_ic", "loss_bc"}``, each a scalar tensor ``()``.
    """
    if cfg.pce_output:  # every point at the Q Gauss nodes in ξ (pce_output eq. 2)
        gauss = projected_loss_quadrature(case, cfg, interior, model.config.pce_ratio)
        interior = expand_to_nodes(interior[: max(1, len(interior) // len(gauss[0]))], gauss[0])
    d = compute_derivatives(cfg.derivatives, model, interior, case.derivatives_needed,
                            case.components, case.space_names)
    residuals = residual_at_points(case, d, interior)
    if cfg.pce_output:
        loss_pde = projected_residual_loss(residuals, gauss[1], gauss[2], gauss[3])
    elif cfg.causal_bins:
        loss_pde = _causal_residual_loss(sum(r.square() for r in residuals),
                                         interior[:, len(case.lengths)], float(case.T),
                                         cfg.causal_bins, cfg.causal_eps)
    else:
        loss_pde = sum(r.square().mean() for r in residuals)
    ic_index = [case.components.index(c) for c in case.ic_components]
    loss_ic = (model(ic)[:, ic_index] - ic_targets).square().sum(dim=1).mean()
    loss_bc = interior.new_zeros(())
    if cfg.bc == "penalty" and bc_low is not None and bc_high is not None and len(bc_low):
        total = interior.new_zeros(())
        for s, names in periodic_face_derivatives(case).items():
            mask = bc_face == s
            if not bool(mask.any()):
                continue
            lo = compute_derivatives(cfg.derivatives, model, bc_low[mask], names,
                                     case.components, case.space_names)
            hi = compute_derivatives(cfg.derivatives, model, bc_high[mask], names,
                                     case.components, case.space_names)
            total = total + sum((lo[n] - hi[n]).square().sum() for n in names)
        loss_bc = total / len(bc_low)
    return {"loss_pde": loss_pde, "loss_ic": loss_ic, "loss_bc": loss_bc}


def _causal_residual_loss(r2: torch.Tensor, t: torch.Tensor, T: float, bins: int,
                          eps: float) -> torch.Tensor:
    """Causal weighting (Wang, Sankaran & Perdikaris 2022) of the residual loss.

    r2 ``(B,)`` squared residuals (summed over equations), t ``(B,)`` their times.
    With L_i the mean of r2 over the points in time bin i = ⌊t n_b / T⌋ (n_b = ``bins``),

        L_PDE = (1/n_b) Σ_i w_i L_i,   w_i = exp(−ε Σ_{k<i} L_k)   (w not differentiated),

    so a later time bin only counts once the residual before it is small. Empty
    bins contribute 0.
    """
    idx = torch.clamp((t.detach() * (bins / T)).long(), 0, bins - 1)
    total = r2.new_zeros(bins).index_add(0, idx, r2)
    count = torch.bincount(idx, minlength=bins).to(r2.dtype)
    per_bin = total / torch.clamp(count, min=1.0)
    before = torch.cumsum(per_bin.detach(), 0) - per_bin.detach()
    weights = torch.exp(-eps * before)
    return (weights * per_bin).mean()


def _check_finite(terms: Mapping[str, torch.Tensor], step: int, lr: float) -> None:
    for name, value in terms.items():
        v = float(value.detach())
        if not np.isfinite(v):
            raise TrainingDivergedError(
                f"training diverged at step {step}: {name} is {v}; lower pinn.lr (now {lr:.3g}), "
                "raise the weight of the term that blew up less, or train with pinn.dtype: float64"
            )


def _check_finite_values(terms: Mapping[str, float], where: str, fix: str) -> None:
    for name, value in terms.items():
        if not math.isfinite(value):
            raise TrainingDivergedError(f"training diverged at {where}: {name} is {value}; {fix}")


def checkpoint_path_for(model_path: str | Path) -> Path:
    """``…/model.pt`` → ``…/checkpoint.pt`` (beside the model; not a Snakemake output)."""
    return Path(model_path).with_name("checkpoint.pt")


def _fingerprint(case: PDECase, cfg: PinnConfig, nodes: np.ndarray, seed: int) -> str:
    keep = {k: v for k, v in cfg.to_dict().items()
            if k not in ("checkpoint_every", "lm_checkpoint_every", "time_limit_seconds",
                         "log_every")}
    return json.dumps({"case": repr(case), "pinn": keep, "nodes": nodes.tolist(), "seed": seed},
                      sort_keys=True)


def _to_tensors(pools: CollocationPools, device: torch.device, dtype: torch.dtype
                ) -> dict[str, torch.Tensor]:
    out = {name: torch.as_tensor(getattr(pools, name), dtype=dtype, device=device)
           for name in ("interior", "ic", "ic_targets", "bc_low", "bc_high")}
    out["bc_face"] = torch.as_tensor(pools.bc_face, device=device)
    return out


def _batch(pool: dict[str, torch.Tensor], cfg: PinnConfig, gen: torch.Generator
           ) -> dict[str, torch.Tensor]:
    """One mini-batch drawn uniformly (with replacement) from each pool."""
    def pick(n_pool: int, n: int) -> torch.Tensor:
        return torch.randint(n_pool, (min(n, n_pool),), generator=gen)

    i_q = pick(len(pool["interior"]), cfg.batch_interior).to(pool["interior"].device)
    i_ic = pick(len(pool["ic"]), cfg.batch_ic).to(pool["interior"].device)
    batch = {"interior": pool["interior"][i_q], "ic": pool["ic"][i_ic],
             "ic_targets": pool["ic_targets"][i_ic]}
    if cfg.bc == "penalty":
        i_bc = pick(len(pool["bc_low"]), cfg.batch_bc).to(pool["interior"].device)
        batch |= {"bc_low": pool["bc_low"][i_bc], "bc_high": pool["bc_high"][i_bc],
                  "bc_face": pool["bc_face"][i_bc]}
    return batch


def _weighted(terms: Mapping[str, torch.Tensor], cfg: PinnConfig) -> torch.Tensor:
    return (cfg.lambda_pde * terms["loss_pde"] + cfg.lambda_ic * terms["loss_ic"]
            + cfg.lambda_bc * terms["loss_bc"])


def train(
    case: PDECase,
    cfg: PinnConfig,
    nodes: np.ndarray,
    seed: int = 0,
    device: str = "auto",
    *,
    checkpoint_path: str | Path | None = None,
    resume: bool = True,
    validation: ValidationSet | None = None,
    callbacks: Sequence[Callable[[int, dict[str, float]], None]] = (),
    progress: bool = True,
) -> TrainResult:
    """Train the parametric PINN of ``case`` (module docstring).

    Args:
        case: PDE case; cfg: the ``pinn`` section; nodes: ``(N_s,)`` Gauss nodes ξ^(j)
            (``(N_s, M)`` for M > 1).
        seed: seeds the initial weights, the Latin hypercubes and the mini-batches.
        device: ``auto`` | ``cpu`` | ``cuda``.
        checkpoint_path: where checkpoints go (``None``: no checkpoints).
        resume: continue from ``checkpoint_path`` when it exists and was
            written by the same settings (else it is ignored and overwritten).
        validation: reference values for the validation error and early stopping.
        callbacks: called after every step as ``f(step, logged_values)``.
        progress: a tqdm bar on stderr when it is a terminal (:class:`pinnpce.progress.Progress`;
            the ETA lines in the stage log are written either way).

    Raises:
        TrainingDivergedError: a loss term is NaN/Inf (names the term and step).
    """
    return Trainer(case, cfg, nodes, seed, device, checkpoint_path=checkpoint_path,
                   resume=resume, validation=validation, callbacks=callbacks,
                   progress=progress).run()


class Trainer:
    """One training run of :func:`train`: its state as attributes, one method per phase.

    The constructor seeds torch, builds the network, the collocation pools, the
    first-order optimiser and scheduler, the Levenberg–Marquardt optimiser and the
    batch generators (in this order: it fixes the random numbers each consumes), and
    resumes from ``checkpoint_path`` (:meth:`restore_checkpoint`). :meth:`run` then runs
    :meth:`run_first_order`, :meth:`run_lm` (``lm_steps`` > 0) and :meth:`run_lbfgs`
    (``lbfgs_steps`` > 0) and returns :meth:`result`. Arguments as in :func:`train`;
    nodes: (N_s,) the Gauss nodes in ξ trained with the collocation points.

    Attributes:
        model: the network being trained; pool: the collocation pools as tensors.
        optimizer, scheduler: the first-order optimiser and its learning-rate schedule.
        gen: the generator of the first-order mini-batches; lm_gen: that of the LM batches.
        lm: the Levenberg–Marquardt optimiser (:mod:`pinnpce.pinn.second_order`).
        log: the lists of the ``train_log`` artifact (:data:`LOG_ROW_KEYS`, :data:`LOG_VAL_KEYS`).
        step: steps done in all phases; phase: index into :data:`PHASES`.
        stop_reason: ``"steps"``, ``"early_stopping"`` or ``"time_limit"``.
        best_val, bad_evals, best_state: early-stopping state (best validation error,
            evaluations since, the weights at the best one).
        last: the values of the last log row (handed to the callbacks).
        resumed_from: the step the run resumed at (0: a fresh run).
    """

    def __init__(
        self,
        case: PDECase,
        cfg: PinnConfig,
        nodes: np.ndarray,
        seed: int = 0,
        device: str = "auto",
        *,
        checkpoint_path: str | Path | None = None,
        resume: bool = True,
        validation: ValidationSet | None = None,
        callbacks: Sequence[Callable[[int, dict[str, float]], None]] = (),
        progress: bool = True,
    ) -> None:
        """Set up a fresh run of ``case`` (:func:`train`), then resume it from
        ``checkpoint_path`` when that holds a checkpoint of the same settings."""
        self.case, self.cfg, self.seed = case, cfg, seed
        self.nodes = np.asarray(nodes, dtype=np.float64)
        self.nodes = (self.nodes.reshape(-1) if len(xi_parameters(case)) == 1
                      else self.nodes.reshape(len(self.nodes), -1))  # (N_s,) or (N_s, M)
        self.validation, self.callbacks, self.progress = validation, callbacks, progress
        self.device = resolve_device(device)
        self.dtype = torch.float64 if cfg.dtype == "float64" else torch.float32
        self.lm_dtype = torch.float64 if cfg.lm_dtype == "float64" else self.dtype
        torch.manual_seed(seed)
        self.model = make_network(case, cfg).to(device=self.device, dtype=self.dtype)
        pools = build_pools(case, self.nodes, cfg.n_interior, cfg.n_ic, cfg.n_bc,
                            cfg.xi_sampling, cfg.node_fraction, seed)
        self.pool = _to_tensors(pools, self.device, self.dtype)
        self._set_up_optimisers()
        self.log: dict[str, list[float]] = {k: [] for k in (*LOG_ROW_KEYS, *LOG_VAL_KEYS)}
        self.step, self.elapsed_before, self.cpu_before = 0, 0.0, 0.0
        self.best_val, self.bad_evals = np.inf, 0
        self.phase, self.stop_reason = PHASES.index("first_order"), "steps"
        self.best_state: dict[str, torch.Tensor] | None = None
        self.last: dict[str, float] = {}
        self.fingerprint = _fingerprint(case, cfg, self.nodes, seed)
        self.checkpoint = Path(checkpoint_path) if checkpoint_path is not None else None
        self._start, self._cpu_start = time.perf_counter(), time.process_time()
        self._lm_bar: Progress | None = None
        if self.checkpoint is not None and resume and self.checkpoint.exists():
            self.restore_checkpoint(self.checkpoint)
        self.resumed_from = self.step

    def _set_up_optimisers(self) -> None:
        """The first-order optimiser and its schedule, the LM optimiser and the batch
        generators (seeded seed + 1 and seed + 3) of ``self.model`` under ``self.cfg``."""
        cfg, seed = self.cfg, self.seed
        opt_cls = torch.optim.AdamW if cfg.optimizer == "adamw" else torch.optim.Adam
        self.optimizer = opt_cls(self.model.parameters(), lr=cfg.lr,
                                 weight_decay=cfg.weight_decay)
        self.scheduler: Any
        if cfg.schedule == "cosine":
            self.scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
                self.optimizer, T_max=cfg.steps, eta_min=cfg.lr_min)
        else:
            self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lambda _: 1.0)
        self.gen = torch.Generator().manual_seed(seed + 1)
        self.lm = LevenbergMarquardt(self.model, LMSettings(
            steps=cfg.lm_steps, damping=cfg.lm_damping, average=cfg.lm_average))
        self.lm_gen = torch.Generator().manual_seed(seed + 3)

    # -- clocks, checkpoints, validation, log -------------------------------------------------

    def wall(self) -> float:
        """Wall seconds of training so far, those of the runs before a resume included."""
        return self.elapsed_before + time.perf_counter() - self._start

    def cpu(self) -> float:
        """CPU seconds of training so far, those of the runs before a resume included."""
        return self.cpu_before + time.process_time() - self._cpu_start

    def save_checkpoint(self) -> None:
        """Write the resumable state (model, optimisers, scheduler, batch RNGs, log, step,
        phase, LM and early-stopping state) to ``checkpoint_path`` atomically; no-op without
        one. The dict's keys are the checkpoint format (:meth:`restore_checkpoint`)."""
        if self.checkpoint is None:
            return
        buffer = io.BytesIO()  # in memory, then one atomic write (a full disk: DiskFullError)
        torch.save({"fingerprint": self.fingerprint, "model": self.model.state_dict(),
                    "optimizer": self.optimizer.state_dict(),
                    "scheduler": self.scheduler.state_dict(),
                    "generator": self.gen.get_state(), "log": self.log, "step": self.step,
                    "elapsed": self.wall(), "cpu": self.cpu(), "phase": self.phase,
                    "stop_reason": self.stop_reason, "lm": self.lm.state_dict(),
                    "lm_generator": self.lm_gen.get_state(),
                    "best_val": self.best_val, "bad_evals": self.bad_evals,
                    "best_state": self.best_state, "last": self.last}, buffer)
        write_bytes(self.checkpoint, buffer.getbuffer())

    def restore_checkpoint(self, path: Path) -> bool:
        """Load the state :meth:`save_checkpoint` wrote to ``path`` when its fingerprint
        matches these settings (inside the LM phase the model and pools first go to
        ``lm_dtype``); else leave the fresh state and say so on stderr.

        Returns:
            whether the checkpoint was loaded.
        """
        state = torch.load(path, map_location=self.device, weights_only=False)
        if state.get("fingerprint") != self.fingerprint:
            print(f"pinnpce: ignoring {path}: written by other settings", file=sys.stderr)
            return False
        self.phase, self.stop_reason = state["phase"], state["stop_reason"]
        if self.phase == PHASES.index("lm"):  # the LM phase runs in lm_dtype
            self.model.to(self.lm_dtype)
            self.pool = _cast_pool(self.pool, self.lm_dtype)
            self.lm.load_state_dict(state["lm"])
            self.lm_gen.set_state(state["lm_generator"])
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.gen.set_state(state["generator"])
        self.log = state["log"]
        self.step, self.elapsed_before, self.cpu_before = (state["step"], state["elapsed"],
                                                           state["cpu"])
        self.best_val, self.bad_evals = state["best_val"], state["bad_evals"]
        self.best_state, self.last = state["best_state"], state["last"]
        return True

    def validate(self) -> float:
        """The validation error of the model now (:meth:`ValidationSet.relative_l2`; NaN
        without a validation set), appended to the log's validation columns."""
        val = (self.validation.relative_l2(self.model) if self.validation is not None
               else float("nan"))
        self.log["val_step"].append(self.step)
        self.log["val_rel_l2"].append(val)
        self.log["val_wall_seconds"].append(self.wall())
        self.log["val_cpu_seconds"].append(self.cpu())
        self.log["val_phase"].append(self.phase)
        return val

    def record(self, values: dict[str, float], lr: float, damping: float = float("nan")
               ) -> None:
        """Append one log row: ``values`` (the loss ``J`` and the terms of eq. loss_terms),
        the step, ``lr``, ``damping``, the phase and the clocks; ``values`` become
        :attr:`last`."""
        self.last.clear()
        self.last.update(values)
        for k, v in values.items():
            self.log[k].append(v)
        self.log["step"].append(self.step)
        self.log["lr"].append(lr)
        self.log["damping"].append(damping)
        self.log["phase"].append(self.phase)
        self.log["wall_seconds"].append(self.wall())
        self.log["cpu_seconds"].append(self.cpu())

    def _notify(self) -> None:
        """Call the callbacks with the step and the last log row."""
        for callback in self.callbacks:
            callback(self.step, self.last)

    # -- the phases ----------------------------------------------------------------------------

    def run(self) -> TrainResult:
        """Run the phases still to do (all of them for a fresh run) and return the result."""
        self._start, self._cpu_start = time.perf_counter(), time.process_time()
        self.run_first_order()
        if self.cfg.lm_steps:
            self.run_lm()
        if self.cfg.lbfgs_steps:
            self.run_lbfgs()
        return self.result()

    def run_first_order(self) -> None:
        """Phase 1: Adam/AdamW steps with the cosine (or constant) learning rate on fresh
        mini-batches of the loss J of eq. loss_terms until ``steps``, early stopping or the
        time limit; logs, validates, checkpoints and calls the callbacks on the way. With
        early stopping the model ends with the weights of the best validation error.
        Nothing to do when the run resumed after this phase."""
        cfg, first_order = self.cfg, PHASES.index("first_order")
        bar = _phase_progress(cfg.steps if self.phase == first_order else 0,
                              f"train {self.case.name}", self.step, self.progress)
        while self.phase == first_order and self.step < cfg.steps:
            current, lr = self._first_order_step()
            if self.step % cfg.log_every == 0 or self.step == cfg.steps:
                self.record(current, lr)
                bar.update(1, loss=current["loss"])
            else:
                bar.update(1)
            if self.validation is not None and self.step % cfg.val_every == 0:
                self._early_stopping(self.validate())
            if cfg.time_limit_seconds and self.wall() > cfg.time_limit_seconds:
                self.stop_reason = "time_limit"
            if self.stop_reason != "steps" and (not self.log["step"]
                                                or self.log["step"][-1] != self.step):
                self.record(current, lr)  # the step training stopped at is always in the log
            self._notify()
            if self.step % cfg.checkpoint_every == 0:
                self.save_checkpoint()
            if self.stop_reason != "steps":
                break
        if bar is not None:
            bar.close()
        if self.phase == first_order:
            if self.stop_reason == "early_stopping" and self.best_state is not None:
                self.model.load_state_dict(self.best_state)  # the best validation error's
            self.best_state = None

    def _first_order_step(self) -> tuple[dict[str, float], float]:
        """One optimiser and scheduler step on a fresh mini-batch (NaN guard first).

        Returns:
            the loss terms of eq. loss_terms and the weighted loss ``loss`` of the batch
            before the step, and the learning rate the step used.
        """
        batch = _batch(self.pool, self.cfg, self.gen)
        self.optimizer.zero_grad(set_to_none=True)
        terms = loss_terms(self.model, self.case, self.cfg, **batch)
        lr = self.optimizer.param_groups[0]["lr"]
        _check_finite(terms, self.step + 1, lr)
        total = _weighted(terms, self.cfg)
        total.backward()
        self.optimizer.step()
        self.scheduler.step()
        self.step += 1
        current = {k: float(v.detach()) for k, v in terms.items()}
        current["loss"] = float(total.detach())
        return current, lr

    def _early_stopping(self, val: float) -> None:
        """Track the best validation error ``val`` (a 0.1 % improvement counts) and its
        weights; ``patience`` evaluations without one set the stop reason."""
        if not self.cfg.patience:
            return
        if val < self.best_val * (1.0 - 1e-3):
            self.best_val, self.bad_evals = val, 0
            self.best_state = {k: v.detach().clone() for k, v in self.model.state_dict().items()}
        else:
            self.bad_evals += 1
        if self.bad_evals >= self.cfg.patience:
            self.stop_reason = "early_stopping"

    def run_lm(self) -> None:
        """Phase 2: ``lm_steps`` Levenberg–Marquardt steps on the residual vector of eq.
        loss_terms (:func:`pinnpce.pinn.second_order.run_lm_phase`), each on a fresh batch of
        ``lm_batch`` interior points, in ``lm_dtype``. Entering the phase casts the model
        and pools and writes a checkpoint; a resumed run continues at ``lm.steps_done``."""
        cfg = self.cfg
        if self.phase == PHASES.index("first_order"):
            self.phase = PHASES.index("lm")
            self.model.to(self.lm_dtype)
            self.pool = _cast_pool(self.pool, self.lm_dtype)
            self.save_checkpoint()
        lm_cfg = replace(cfg, batch_interior=cfg.lm_batch)
        self._lm_bar = _phase_progress(cfg.lm_steps, f"train {self.case.name} (LM)",
                                       self.lm.steps_done, self.progress)
        run_lm_phase(self.lm,
                     lambda: residual_system(self.model, self.case, cfg,
                                             _batch(self.pool, lm_cfg, self.lm_gen)),
                     lambda terms: _check_finite_values(terms,
                                                        f"LM step {self.lm.steps_done + 1}",
                                                        "raise pinn.lm_damping or shorten "
                                                        "pinn.lm_steps"),
                     self._lm_step_done)
        self._lm_bar.close()

    def _lm_step_done(self, values: dict[str, float]) -> None:
        """After one LM step: log its row (loss and terms of the batch before the step, the
        damping μ), validate the averaged iterate every ``lm_val_every`` steps and at the
        end, call the callbacks and checkpoint every ``lm_checkpoint_every`` steps."""
        cfg, lm = self.cfg, self.lm
        self.step += 1
        self._lm_bar.update(1, loss=values["loss"], damping=values["damping"])
        self.record({k: values[k] for k in ("loss", *LOSS_TERMS)}, float("nan"),
                    values["damping"])
        if self.validation is not None and (lm.steps_done % cfg.lm_val_every == 0
                                            or lm.steps_done == cfg.lm_steps):
            with lm.averaged_parameters():  # the model the phase would hand on now
                val = self.validate()
            LOGGER.info("train %s: LM step %d/%d loss %.3e damping %.2e validation %.3e",
                        self.case.name, lm.steps_done, cfg.lm_steps, values["loss"],
                        values["damping"], val)
        self._notify()
        if lm.steps_done % cfg.lm_checkpoint_every == 0:
            self.save_checkpoint()

    def run_lbfgs(self) -> None:
        """Phase 3: the L-BFGS polish of J (eq. loss_terms) on one fixed batch of
        ``lbfgs_batch`` interior points (:func:`_lbfgs_polish`; in float64 with
        ``lbfgs_dtype: float64``); logs one row, ``step`` advanced by the iterations done."""
        cfg = self.cfg
        self.phase = PHASES.index("lbfgs")
        if cfg.lbfgs_dtype == "float64" and next(self.model.parameters()).dtype != torch.float64:
            self.model.double()  # float64 polish: the line search resolves smaller loss changes
        self.pool = _cast_pool(self.pool, next(self.model.parameters()).dtype)
        LOGGER.info("train %s: L-BFGS polish, at most %d iterations on %d interior points",
                    self.case.name, cfg.lbfgs_steps, cfg.lbfgs_batch)
        polish_start = time.perf_counter()
        values, iterations = _lbfgs_polish(self.model, self.case, cfg, self.pool, self.seed)
        LOGGER.info("train %s: L-BFGS polish done, %d iterations in %s, loss %.3e",
                    self.case.name, iterations,
                    format_seconds(time.perf_counter() - polish_start),
                    values.get("loss", float("nan")))
        self.step += iterations  # L-BFGS may stop before lbfgs_steps (tolerance reached)
        self.record(values, float("nan"))

    # -- the result ----------------------------------------------------------------------------

    def final_validation(self) -> float:
        """The validation error of the final model: that of the last validation when it was
        at the last step, else a new one (NaN without a validation set)."""
        if self.validation is None:
            return float("nan")
        if self.log["val_step"] and self.log["val_step"][-1] == self.step:
            return self.log["val_rel_l2"][-1]
        return self.validate()

    def result(self) -> TrainResult:
        """The :class:`TrainResult` of the run: model, log arrays, clocks, the last logged
        loss terms (eq. loss_terms), the final validation error and the stop reason."""
        val = self.final_validation()
        seconds = self.wall()
        arrays = {k: np.asarray(v, dtype=np.float64) for k, v in self.log.items()}
        final = {k: self.last.get(k, float("nan")) for k in ("loss", *LOSS_TERMS)}
        return TrainResult(model=self.model, log=arrays, train_seconds=seconds,
                           final_losses=final, val_rel_l2=val, stop_reason=self.stop_reason,
                           resumed_from_step=self.resumed_from,
                           extra={"cpu_seconds": self.cpu(),
                                  "phase_labels": [_FIRST_ORDER_LABEL[self.cfg.optimizer],
                                                   "LM", "L-BFGS"]})


def _phase_progress(total: int, desc: str, done: int, show: bool) -> Progress | None:
    """The :class:`~pinnpce.progress.Progress` of one training phase of ``total`` steps,
    ``done`` of them already (a resumed run); ``None`` when the phase has no steps to run."""
    if total <= 0:
        return None
    return Progress(total, desc, "step", initial=min(done, total),
                    terminal=None if show else False)


def _cast_pool(pool: dict[str, torch.Tensor], dtype: torch.dtype) -> dict[str, torch.Tensor]:
    return {k: v.to(dtype) if v.is_floating_point() else v for k, v in pool.items()}


def _lbfgs_polish(model: ParametricMLP, case: PDECase, cfg: PinnConfig,
                  pool: dict[str, torch.Tensor], seed: int) -> tuple[dict[str, float], int]:
    """L-BFGS (strong Wolfe) on one fixed batch of ``lbfgs_batch`` interior points.

    Returns the loss terms of the last evaluation and the iterations done (≤ ``lbfgs_steps``).
    """
    gen = torch.Generator().manual_seed(seed + 2)
    fixed_cfg = replace(cfg, batch_interior=cfg.lbfgs_batch)
    batch = _batch(pool, fixed_cfg, gen)
    optimizer = torch.optim.LBFGS(model.parameters(), lr=1.0, max_iter=cfg.lbfgs_steps,
                                  history_size=50, line_search_fn="strong_wolfe")
    values: dict[str, float] = {}

    def closure() -> torch.Tensor:
        optimizer.zero_grad(set_to_none=True)
        terms = loss_terms(model, case, cfg, **batch)
        _check_finite(terms, -1, 1.0)
        total = _weighted(terms, cfg)
        total.backward()
        values.update({k: float(v.detach()) for k, v in terms.items()})
        values["loss"] = float(total.detach())
        return total

    optimizer.step(closure)
    first = next(iter(model.parameters()))
    return values, int(optimizer.state[first].get("n_iter", cfg.lbfgs_steps))


def write_train_log(path: str | Path, result: TrainResult, provenance: Mapping[str, Any]
                    ) -> Path:
    """Write the ``train_log`` artifact (INTERFACES.md layout) from a :class:`TrainResult`."""
    attrs = {"train_seconds": result.train_seconds, "stop_reason": result.stop_reason,
             "val_rel_l2": result.val_rel_l2, "resumed_from_step": result.resumed_from_step,
             "phases": list(PHASES),
             "phase_labels": list(result.extra.get("phase_labels", PHASES))}
    if "cpu_seconds" in result.extra:
        attrs["train_cpu_seconds"] = float(result.extra["cpu_seconds"])
    return write_artifact(path, "train_log", result.log, attrs=attrs, provenance=dict(provenance))
