"""The initial condition w_0(x[, y]; ν(ξ)) as a torch Fourier series, for ``pinn.ic: hard``.

The hard initial-condition constraint (``pinn.ic: hard``) writes each
IC component as

    w_c(x, t, ξ) = w_0,c(x; ν(ξ)) + φ(t) N_c(x, t, ξ),   φ(0) = 0,

so w(x, 0, ξ) = w_0 exactly and L_IC (eq. pinn_7) vanishes. The residual
needs w_0 and its space derivatives up to third order (KdV) inside the
network, exactly and in torch. On the periodic box every case's w_0 is a
smooth periodic function, so it is represented by its Fourier series

    w_0,c(x; ξ) = Re Σ_m ĉ_{c,m}(ξ) exp(i ω_m · x),   ω_m = 2π k_m / L  (k_m ∈ Z^d),
    ∂_s^j w_0,c = Re Σ_m (i ω_{m,s})^j ĉ_{c,m}(ξ) exp(i ω_m · x),

with the coefficients ĉ from an FFT of ``case.initial_condition`` on a fine
grid (only modes with |ĉ| above 1e-16 of the largest kept; w_0 is real, so
only the half-space k ≻ 0 is stored, doubled, plus k = 0). When w_0 depends
on ν (Burgers: the Cole–Hopf profile at t = 0), each coefficient is a smooth
function of ξ and is interpolated by a Chebyshev polynomial of degree M − 1
on the ξ support ([-1, 1] for Legendre, [-8, 8] for Hermite: beyond it the
polynomial extrapolates), ĉ(ξ) = Σ_q a_q T_q(z(ξ)) with a_q fitted at the M
Chebyshev points (first kind). :func:`fit_initial_condition` checks the
series against ``case.initial_condition`` at fresh points (x on a grid, ξ
off the fitting points) and refuses a fit worse than ``tol`` (relative to
max |w_0|), naming the setting to raise.

With D > 1 uncertain parameters (ξ ∈ R^D, :func:`pinnpce.pdes.base.uncertain_parameters`;
Navier–Stokes: ν and the amplitude A_0 of the initial mode) the coefficients are a tensor
Chebyshev interpolant,

    ĉ(ξ) = Σ_{q_1..q_D} a_{q_1..q_D} Π_k T_{q_k}(z_k(ξ_k)),

fitted at the tensor product of the M Chebyshev points of each dimension (a dimension on
which w_0 does not depend keeps one point), at most
:data:`MAX_IC_XI_NODES` nodes in all. D = 1 is the series above
unchanged.

Arrays: ``wavevectors (n_modes, d)`` int; ``coef_re``/``coef_im``
``(n_modes, n_ic, Q)`` float64 (Chebyshev coefficients in ξ of Re/Im ĉ; Q = M, or
Π_k q_k with D > 1, the tensor index flattened in C order, ξ_1 slowest);
``xi_points (D,)`` the q_k (empty for D = 1), ``xi_ranges`` the D intervals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from pinnpce.pdes.base import PDECase, parameter_values, uncertain_parameters

__all__ = ["MAX_IC_XI_NODES", "ICSeries", "fit_initial_condition", "ICFitError", "evaluate_series",
           "series_tensors", "xi_range_for"]

#: ξ interval of the Chebyshev interpolation per polynomial family.
_XI_RANGE = {"legendre": (-1.0, 1.0), "hermite": (-8.0, 8.0)}
_KEEP = 1e-16  # modes with |ĉ| below this fraction of max |ĉ| are dropped
#: Most tensor Chebyshev nodes in ξ with D > 1 parameters (``pinn.ic_xi_points``^D): each is
#: one FFT of w_0, and every evaluation contracts the series over all of them. Checked before
#: any job by its copy ``pinnpce.config.xi_space.MAX_IC_XI_NODES``.
MAX_IC_XI_NODES = 4096


class ICFitError(ValueError):
    """The Fourier/Chebyshev series does not reproduce the initial condition to ``tol``."""


@dataclass(frozen=True)
class ICSeries:
    """A fitted series (module docstring for the shapes)."""

    wavevectors: np.ndarray
    coef_re: np.ndarray
    coef_im: np.ndarray
    xi_range: tuple[float, float]
    lengths: tuple[float, ...]
    fit_error: float
    xi_points: tuple[int, ...] = ()
    xi_ranges: tuple[tuple[float, float], ...] = ()


def xi_range_for(family: str) -> tuple[float, float]:
    """The ξ interval of the Chebyshev interpolation for the pce ``family``.

    Legendre and Hermite: the table above; another family (``jacobi(...)``,
    ``laguerre(...)``): its support, with an infinite end replaced by the quantile
    of the collocation sampler's clipped tail (``pinnpce.pinn.collocation.XI_TAIL``).
    """
    if family in _XI_RANGE:
        return _XI_RANGE[family]
    from pinnpce import pce
    from pinnpce.pinn.collocation import XI_TAIL

    try:
        fam = pce.get_family(family)
    except pce.PCEError:
        raise ValueError(f"no xi interval for polynomial family {family!r}") from None
    lower, upper = fam.support
    if fam.quantile is None and not (np.isfinite(lower) and np.isfinite(upper)):
        raise ValueError(f"no xi interval for polynomial family {family!r} (unbounded, and "
                         "no quantile function)")
    if not np.isfinite(lower):
        lower = float(fam.quantile(np.array([XI_TAIL]))[0])
    if not np.isfinite(upper):
        upper = float(fam.quantile(np.array([1.0 - XI_TAIL]))[0])
    return float(lower), float(upper)


def _chebyshev_points(m: int, lo: float, hi: float) -> np.ndarray:
    """M Chebyshev points of the first kind mapped to [lo, hi]. Shape (M,)."""
    z = np.cos(np.pi * (np.arange(m) + 0.5) / m)
    return 0.5 * (lo + hi) + 0.5 * (hi - lo) * z


def _w0_on_grid(case: PDECase, n_grid: int, xi: float) -> np.ndarray:
    """w_0 of the IC components on the n_grid^d periodic grid: ``(n_ic, n_grid, ...)``."""
    axes = [np.arange(n_grid, dtype=np.float64) * (length / n_grid) for length in case.lengths]
    mesh = np.meshgrid(*axes, indexing="ij")
    w0 = case.initial_condition(*mesh, nu=case.parameter.from_standard(xi))
    return np.stack([np.broadcast_to(np.asarray(w0[c], dtype=np.float64), mesh[0].shape)
                     for c in case.ic_components])


def _ic_spectra(case: PDECase, n_grid: int, xi_nodes: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Normalised FFTs of w_0 at the ξ nodes (M,): ``(M, n_ic, n_grid, ...)`` and the nodes,
    both cut to the first node when w_0 does not depend on ν."""
    d = len(case.lengths)
    samples = [_w0_on_grid(case, n_grid, x) for x in xi_nodes]
    if not all(np.all(np.isfinite(w)) for w in samples):
        raise ICFitError(f"case {case.name!r}: the initial condition is not finite on the "
                         "periodic grid; fix it (pinn.ic: hard needs w_0 in closed form)")
    spectra = np.stack([np.fft.fftn(w, axes=tuple(range(1, d + 1))) / n_grid**d
                        for w in samples])  # (M, n_ic, n_grid, ...)
    if np.max(np.abs(spectra - spectra[:1])) <= 1e-15 * np.max(np.abs(spectra)):
        spectra, xi_nodes = spectra[:1], xi_nodes[:1]  # w_0 does not depend on ν
    return spectra, xi_nodes


def _kept_modes(name: str, k: np.ndarray, amp: np.ndarray, n_grid: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """Mask of the wavevectors ``k`` (modes, d) kept and their weights (modes,), from the
    per-mode amplitude ``amp`` (modes,); raises ICFitError when the upper band is not empty."""
    top = float(amp.max())
    if top == 0.0:
        keep = np.zeros(len(amp), dtype=bool)
        keep[0] = True
    else:
        keep = amp > _KEEP * top
        high = np.max(np.abs(k), axis=1) >= n_grid // 4
        if np.any(amp[high] > 1e-13 * top):
            raise ICFitError(
                f"case {name!r}: the initial condition is not resolved by {n_grid} Fourier "
                f"points per dimension (upper-band amplitude {amp[high].max() / top:.1e}); it "
                "must be smooth and periodic on the box")
    # Real fields: ĉ_{−k} = conj(ĉ_k), so keep the half-space k ≻ 0 (first nonzero entry
    # positive) with weight 2 and k = 0 with weight 1: Re Σ over all k is unchanged.
    first = np.array([row[np.nonzero(row)[0][0]] if np.any(row) else 0 for row in k])
    keep &= first >= 0
    weight = np.where(first > 0, 2.0, 1.0)
    return keep, weight


def fit_initial_condition(case: PDECase, n_grid: int = 0, xi_points: int = 24,
                          tol: float = 1e-10) -> ICSeries:
    """Fourier series of ``case.initial_condition``, Chebyshev-interpolated in ξ (module docstring).

    Args:
        case: the PDE case (periodic box, IC components, parameter map).
        n_grid: FFT points per space dimension (0: 1024 in 1D, 64 in 2D, 32 in 3D).
        xi_points: M, Chebyshev points in ξ (used only when w_0 depends on ν).
        tol: accepted max |series − w_0| / max |w_0| at the check points.

    Raises:
        ICFitError: the series misses ``tol`` (the message names ``pinn.ic_xi_points``)
            or the grid does not resolve w_0 (energy in the upper half of the band).
    """
    d = len(case.lengths)
    n_grid = int(n_grid) or {1: 1024, 2: 64}.get(d, 32)
    if xi_points < 1:
        raise ICFitError(f"pinn.ic_xi_points must be >= 1, got {xi_points}")
    if len(uncertain_parameters(case)) > 1:
        return _accept(case, _fit_tensor(case, n_grid, xi_points), xi_points, tol)
    lo, hi = xi_range_for(case.parameter.pce_family)
    xi_nodes = _chebyshev_points(xi_points, lo, hi)
    spectra, xi_nodes = _ic_spectra(case, n_grid, xi_nodes)
    freqs = np.meshgrid(*([np.fft.fftfreq(n_grid, 1.0 / n_grid)] * d), indexing="ij")
    k = np.stack([f.reshape(-1) for f in freqs], axis=1).astype(np.int64)  # (n_grid^d, d)
    flat = spectra.reshape(len(xi_nodes), len(case.ic_components), -1)  # (M, n_ic, modes)
    keep, weight = _kept_modes(case.name, k, np.max(np.abs(flat), axis=(0, 1)), n_grid)
    coef = flat[:, :, keep] * weight[keep]  # (M, n_ic, n_modes) complex
    m = len(xi_nodes)
    z = (2.0 * xi_nodes - (lo + hi)) / (hi - lo)
    vander = np.polynomial.chebyshev.chebvander(z, m - 1)  # (M, M)
    cheb = np.linalg.solve(vander, coef.reshape(m, -1)).reshape(coef.shape)  # (M, n_ic, n_modes)
    cheb = np.transpose(cheb, (2, 1, 0))  # (n_modes, n_ic, M)
    series = ICSeries(wavevectors=k[keep], coef_re=np.ascontiguousarray(cheb.real),
                      coef_im=np.ascontiguousarray(cheb.imag), xi_range=(lo, hi),
                      lengths=tuple(float(v) for v in case.lengths), fit_error=0.0)
    return _accept(case, series, xi_points, tol)


def _accept(case: PDECase, series: ICSeries, xi_points: int, tol: float) -> ICSeries:
    """``series`` with its checked fit error (:func:`_check`); ICFitError above ``tol``."""
    error = _check(case, series)
    if error > tol:
        raise ICFitError(
            f"case {case.name!r}: the Fourier/Chebyshev series of the initial condition is off "
            f"by {error:.1e} (relative to max |w_0|; accepted {tol:.0e}); raise "
            f"pinn.ic_xi_points (now {xi_points}) or use pinn.ic: soft")
    return ICSeries(series.wavevectors, series.coef_re, series.coef_im, series.xi_range,
                    series.lengths, error, series.xi_points, series.xi_ranges)


def _w0_on_grid_at(case: PDECase, n_grid: int, xi: np.ndarray) -> np.ndarray:
    """w_0 at one point ``xi (D,)`` of all D parameters on the periodic grid:
    ``(n_ic, n_grid, ...)``."""
    axes = [np.arange(n_grid, dtype=np.float64) * (length / n_grid) for length in case.lengths]
    mesh = np.meshgrid(*axes, indexing="ij")
    nu, further = parameter_values(uncertain_parameters(case), xi)
    w0 = case.initial_condition(*mesh, nu=nu, **further)
    return np.stack([np.broadcast_to(np.asarray(w0[c], dtype=np.float64), mesh[0].shape)
                     for c in case.ic_components])


def _tensor_spectra(case: PDECase, n_grid: int, axes: list[np.ndarray]
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Normalised FFTs of w_0 at the tensor nodes of the per-dimension points ``axes``
    ``[(q_k,)]``: ``(q_1, .., q_D, n_ic, n_grid^d)`` and the axes, each dimension on which
    w_0 does not depend cut to its first point."""
    shape = tuple(len(a) for a in axes)
    if int(np.prod(shape)) > MAX_IC_XI_NODES:
        raise ICFitError(
            f"pinn.ic_xi_points = {shape[0]} gives {int(np.prod(shape))} Chebyshev nodes in "
            f"M = {len(shape)} dimensions, above the budget of {MAX_IC_XI_NODES} "
            "(pinnpce.pinn.initial.MAX_IC_XI_NODES); lower it or use pinn.ic: soft")
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
    samples = np.stack([_w0_on_grid_at(case, n_grid, xi) for xi in nodes])
    if not np.all(np.isfinite(samples)):
        raise ICFitError(f"case {case.name!r}: the initial condition is not finite on the "
                         "periodic grid; fix it (pinn.ic: hard needs w_0 in closed form)")
    d = len(case.lengths)
    spectra = np.fft.fftn(samples, axes=tuple(range(2, d + 2))) / n_grid**d
    spectra = spectra.reshape(*shape, samples.shape[1], -1)
    top = np.max(np.abs(spectra))
    axes = list(axes)
    for k in range(len(axes)):
        first = spectra.take([0], axis=k)
        if np.max(np.abs(spectra - first)) <= 1e-15 * top:
            spectra, axes[k] = first, axes[k][:1]  # w_0 does not depend on ξ_k
    return spectra, axes


def _fit_tensor(case: PDECase, n_grid: int, xi_points: int) -> ICSeries:
    """The unchecked series for D > 1 parameters (module docstring), ``xi_points`` Chebyshev
    points per dimension."""
    d = len(case.lengths)
    ranges = [xi_range_for(p.pce_family) for p in uncertain_parameters(case)]
    axes = [_chebyshev_points(xi_points, lo, hi) for lo, hi in ranges]
    spectra, axes = _tensor_spectra(case, n_grid, axes)
    counts = tuple(len(a) for a in axes)
    n_ic = len(case.ic_components)
    freqs = np.meshgrid(*([np.fft.fftfreq(n_grid, 1.0 / n_grid)] * d), indexing="ij")
    k = np.stack([f.reshape(-1) for f in freqs], axis=1).astype(np.int64)  # (n_grid^d, d)
    amp = np.max(np.abs(spectra.reshape(-1, n_ic, k.shape[0])), axis=(0, 1))
    keep, weight = _kept_modes(case.name, k, amp, n_grid)
    coef = spectra[..., keep] * weight[keep]  # (q_1, .., q_D, n_ic, n_modes) complex
    for dim, (lo, hi) in enumerate(ranges):  # solve the Kronecker system one axis at a time
        z = (2.0 * axes[dim] - (lo + hi)) / (hi - lo)
        vander = np.polynomial.chebyshev.chebvander(z, counts[dim] - 1)  # (q_k, q_k)
        moved = np.moveaxis(coef, dim, 0)
        solved = np.linalg.solve(vander, moved.reshape(counts[dim], -1)).reshape(moved.shape)
        coef = np.moveaxis(solved, 0, dim)
    cheb = np.transpose(coef.reshape(-1, n_ic, coef.shape[-1]), (2, 1, 0))  # (n_modes, n_ic, Q)
    return ICSeries(wavevectors=k[keep], coef_re=np.ascontiguousarray(cheb.real),
                    coef_im=np.ascontiguousarray(cheb.imag), xi_range=ranges[0],
                    lengths=tuple(float(v) for v in case.lengths), fit_error=0.0,
                    xi_points=counts, xi_ranges=tuple(ranges))


def _check(case: PDECase, series: ICSeries, n_check: int = 97) -> float:
    """max |series − w_0| / max |w_0| on an n_check^d grid (off the FFT grid) at 5 ξ values."""
    parameters = uncertain_parameters(case)
    per_dim = [_check_values(p.pce_family, r) for p, r in
               zip(parameters, series.xi_ranges or (series.xi_range,), strict=True)]
    if len(parameters) == 1:
        xis = per_dim[0][:, None]  # (5, 1)
    else:  # 25 points: ξ_k = value (j + s k) mod 5 of dimension k (every pair for D = 2)
        xis = np.array([[v[(j + s * dim) % 5] for dim, v in enumerate(per_dim)]
                        for s in range(5) for j in range(5)])
    axes = [(np.arange(n_check) + 0.37) * (length / n_check) for length in case.lengths]
    mesh = np.meshgrid(*axes, indexing="ij")
    coords = np.stack([g.reshape(-1) for g in mesh], axis=1)
    worst, scale = 0.0, 0.0
    for xi in xis:
        nu, further = parameter_values(parameters, xi)
        ref = case.initial_condition(*mesh, nu=nu, **further)
        pts = torch.from_numpy(np.column_stack([coords, np.zeros(len(coords)),
                                                np.broadcast_to(xi, (len(coords), len(xi)))]))
        got = evaluate_series(series_tensors(series), pts, {})[0].numpy()
        for i, c in enumerate(case.ic_components):
            r = np.broadcast_to(np.asarray(ref[c], dtype=np.float64), mesh[0].shape).reshape(-1)
            worst = max(worst, float(np.max(np.abs(got[:, i] - r))))
            scale = max(scale, float(np.max(np.abs(r))))
    return worst / scale if scale > 0 else worst


def _check_values(family: str, xi_range: tuple[float, float]) -> np.ndarray:
    """The 5 check values of ξ in ``xi_range`` (off the Chebyshev points; Hermite: [-6, 6])."""
    lo, hi = xi_range
    if family == "hermite":
        lo, hi = -6.0, 6.0
    return np.array([lo, 0.5 * lo + 0.1 * hi, 0.123, 0.77 * hi, hi])


def series_tensors(series: ICSeries) -> dict[str, torch.Tensor]:
    """The float64 tensors :func:`evaluate_series` reads (``omega`` (n_modes, d) = 2πk/L);
    with D > 1 parameters ``xi_range (D, 2)`` and ``xi_points (D,)``."""
    return {"wavevectors": torch.as_tensor(series.wavevectors, dtype=torch.float64),
            "coef_re": torch.as_tensor(series.coef_re, dtype=torch.float64),
            "coef_im": torch.as_tensor(series.coef_im, dtype=torch.float64),
            "xi_range": torch.tensor(series.xi_range, dtype=torch.float64),
            "lengths": torch.tensor(series.lengths, dtype=torch.float64)} | ({
                "xi_range": torch.tensor(series.xi_ranges, dtype=torch.float64),
                "xi_points": torch.tensor(series.xi_points, dtype=torch.float64)}
                if series.xi_points else {})


def _chebyshev_basis(z: torch.Tensor, m: int) -> torch.Tensor:
    """[T_0(z), .., T_{m−1}(z)] by the three-term recurrence: z (N,) -> (N, m)."""
    basis = [torch.ones_like(z)]
    if m > 1:
        basis.append(z)
    for _ in range(2, m):
        basis.append(2.0 * z * basis[-1] - basis[-2])
    return torch.stack(basis, dim=1)


def _tensor_chebyshev(xi_range: torch.Tensor, xi_points: torch.Tensor, xi: torch.Tensor
                      ) -> torch.Tensor:
    """Π_k T_{q_k}(z_k(ξ_k)) for every tensor index, C order (ξ_1 slowest): ``xi_range (D, 2)``,
    ``xi_points (D,)``, ``xi (N, >= D)`` -> ``(N, Π_k q_k)``."""
    cheb = torch.ones_like(xi[:, :1])
    for k, ((lo, hi), q) in enumerate(zip(xi_range.tolist(), xi_points.tolist(), strict=True)):
        basis = _chebyshev_basis((2.0 * xi[:, k] - (lo + hi)) / (hi - lo), int(q))
        cheb = (cheb[:, :, None] * basis[:, None, :]).reshape(len(xi), -1)
    return cheb


def evaluate_series(tables: dict[str, torch.Tensor], inputs: torch.Tensor,
                    orders: dict[int, int]) -> tuple[torch.Tensor, dict[tuple[int, int],
                                                                          torch.Tensor]]:
    """w_0 and its space derivatives at ``inputs (N, d + 1 + D)`` (columns ``[x, (y), t, ξ]``).

    Args:
        tables: ``wavevectors (n_modes, d)`` (integer k, as float), ``lengths (d,)``,
            ``coef_re``/``coef_im (n_modes, n_ic, Q)``, ``xi_range (2,)``, or with D > 1
            ``xi_range (D, 2)`` and ``xi_points (D,)``; any dtype, cast to ``inputs.dtype``.
        orders: input column -> highest derivative order; space columns only
            (other columns get zero derivatives).

    Returns:
        ``(w0 (N, n_ic), {(column, j): ∂^j w0 (N, n_ic)})`` for j = 1..orders[column].
    """
    dtype = inputs.dtype
    k = tables["wavevectors"].to(dtype)
    d = k.shape[1]
    omega = 2.0 * math.pi * k / tables["lengths"].to(dtype)  # (n_modes, d)
    re, im = tables["coef_re"].to(dtype), tables["coef_im"].to(dtype)
    n_modes, n_ic, m = re.shape
    if "xi_points" in tables:
        cheb = _tensor_chebyshev(tables["xi_range"], tables["xi_points"], inputs[:, d + 1:])
    else:
        lo, hi = (float(v) for v in tables["xi_range"])
        cheb = _chebyshev_basis((2.0 * inputs[:, d + 1] - (lo + hi)) / (hi - lo), m)
    phase = inputs[:, :d] @ omega.T  # (N, n_modes)
    cos, sin = torch.cos(phase), torch.sin(phase)

    def combine(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        # Re[(a + ib)(cos + i sin)] = a cos − b sin, contracted over modes, then over T_q(ξ).
        g = cos @ a.reshape(n_modes, -1) - sin @ b.reshape(n_modes, -1)  # (N, n_ic·M)
        return (g.reshape(-1, n_ic, m) * cheb[:, None, :]).sum(dim=2)  # (N, n_ic)

    value = combine(re, im)
    derivs: dict[tuple[int, int], torch.Tensor] = {}
    for column, top in orders.items():
        for j in range(1, top + 1):
            if column >= d:
                derivs[(column, j)] = torch.zeros_like(value)
                continue
            w = (omega[:, column] ** j).reshape(n_modes, 1, 1)
            # (i ω)^j (a + ib): i^j cycles through 1, i, −1, −i.
            a, b = {0: (re, im), 1: (-im, re), 2: (-re, -im), 3: (im, -re)}[j % 4]
            derivs[(column, j)] = combine(w * a, w * b)
    return value, derivs
