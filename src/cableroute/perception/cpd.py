"""Non-rigid Coherent Point Drift (Myronenko & Song, 2010) for tracking a chain of cable nodes.

Notation follows the paper's Sec. IV-A3 (not CPD's): the *points* ``Y`` (M, D) are the observed
point cloud, the *prior* ``X`` (N, D) holds the cable nodes of the previous frame, which are the
centroids of a Gaussian mixture moved by a smooth displacement field ``T = X + G W`` with
``G_ij = exp(-|x_i - x_j|^2 / (2 beta^2))``. EM alternates

* E-step: ``P_mn = exp(-|y_m - T_n|^2 / (2 sigma2)) / (sum_k exp(...) + c)``, with the uniform
  outlier term ``c = (2 pi sigma2)^(D/2) w / (1 - w) N / M``;
* M-step: ``(d(P1) G + lam sigma2 I + mu' L'L G) W = P Y - d(P1) X`` (CPD's Eq. 22, plus the
  optional shape term below), then the closed-form update of ``sigma2``.

Speed (N = 50, M = 2000): the E-step is written as one (M, D+2) x (D+2, N) product that gives the
exponent directly, one in-place ``exp`` and one (N, M) x (M, D+1) product that gives both ``P Y``
and ``P1``, in float32 by default (points are centred first, so float32 keeps ~1e-7 m
resolution); the N x N solve stays in float64. ``G`` (and ``L'L G``) is computed once per call.
An N x N LU solve per iteration costs microseconds at N = 50, so no low-rank factorisation of G
is used (CPD's fast variant pays off only for N in the thousands). Warm starting ``sigma2`` from
the previous frame and stopping when no node moves more than ``tol`` give 5-20 iterations per
tracking step.

Extras for tracking under occlusion (both documented in docs/perception.md):

* ``anchors``: nodes pinned to known positions (the fixed end, nodes held by grippers). Each
  anchor is a virtual point of weight ``anchor_weight * Np / N`` (``Np / N`` is the average
  posterior mass of a node) that only its node explains; it enters ``P1`` and ``P Y`` in the
  M-step, so the coherent field carries its pull to the neighbouring nodes. Virtual points do
  not enter the ``sigma2`` update.
* ``mu``: a shape-preserving term ``mu' / 2 |L (T - X)|^2`` with ``L`` the second difference
  along the chain and ``mu' = mu * Np / N``: the displacement of the chain stays locally linear
  along the chain, which keeps occluded stretches (no points, ``P1 ~ 0``) from folding onto
  their visible neighbours. Unlike ``G``, ``L`` couples nodes by chain order, not by distance.

After registration the nodes are not evenly spaced; :func:`equalize_spacing` applies the paper's
remedy (re-sampling along the registered chain).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import float_array, is_whole_number, resample_polyline

SIGMA2_MIN = 1e-8
"""Lower bound on sigma2, m^2 (0.1 mm), against a degenerate mixture."""


@dataclass(frozen=True, eq=False)
class CPDResult:
    """Outcome of :func:`cpd_register`.

    Attributes:
        nodes: (N, D) registered nodes ``T``, same frame and units as the inputs.
        sigma2: final mixture variance, m^2 (warm start for the next frame).
        iterations: EM iterations run.
        converged: whether the largest node step fell below ``tol`` before ``max_iter``.
        inlier_fraction: fraction of the points explained by the mixture (1 - outlier posterior),
            in [0, 1].
    """

    nodes: NDArray[np.float64]
    sigma2: float
    iterations: int
    converged: bool
    inlier_fraction: float


def gaussian_kernel(x: NDArray[np.floating], beta: float) -> NDArray[np.float64]:
    """(N, N) Gaussian kernel ``exp(-|x_i - x_j|^2 / (2 beta^2))`` of (N, D) points."""
    x = np.asarray(x, dtype=np.float64)
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    return np.exp(-d2 / (2.0 * beta * beta))


def second_difference(n: int) -> NDArray[np.float64]:
    """(n - 2, n) second-difference operator along a chain (rows ``[1, -2, 1]``)."""
    L = np.zeros((max(n - 2, 0), n))
    idx = np.arange(n - 2)
    L[idx, idx], L[idx, idx + 1], L[idx, idx + 2] = 1.0, -2.0, 1.0
    return L


def initial_sigma2(points: NDArray[np.floating], prior: NDArray[np.floating]) -> float:
    """CPD's initial variance ``sum_mn |y_m - x_n|^2 / (D M N)``, m^2, without the (M, N) array."""
    y = np.asarray(points, dtype=np.float64)
    x = np.asarray(prior, dtype=np.float64)
    m, n, d = len(y), len(x), y.shape[1]
    total = n * np.sum(y * y) + m * np.sum(x * x) - 2.0 * y.sum(axis=0) @ x.sum(axis=0)
    return float(max(total / (d * m * n), SIGMA2_MIN))


def warm_sigma2(
    points: NDArray[np.floating],
    prior: NDArray[np.floating],
    previous: float | None = None,
    *,
    w: float = 0.1,
    floor: float = 1e-5,
) -> float:
    """Warm-start variance for a tracking step, m^2.

    The previous frame's variance, raised to the current misfit: the mean squared distance of
    each point to its nearest prior node over the best ``1 - w`` share of the points, divided by
    D. A fast motion then starts with a wide enough mixture instead of treating the moved part
    as outliers; outliers (the worst ``w`` share) do not inflate it.

    Args:
        points: (M, D) points, m.
        prior: (N, D) prior nodes, m.
        previous: the previous frame's final ``sigma2`` (None: not known).
        w: outlier share to trim.
        floor: smallest value returned, m^2.
    """
    y = np.asarray(points, dtype=np.float64)
    x = np.asarray(prior, dtype=np.float64)
    c = x.mean(axis=0)
    y32, x32 = (y - c).astype(np.float32), (x - c).astype(np.float32)
    d2 = y32 @ (-2.0 * x32.T)
    d2 += np.einsum("nd,nd->n", x32, x32)[None, :]
    near = d2.min(axis=1) + np.einsum("md,md->m", y32, y32)
    k = max(1, int(round((1.0 - w) * len(near))))
    trimmed = np.partition(np.maximum(near, 0.0), k - 1)[:k] if k < len(near) else near
    return float(max(previous or 0.0, float(trimmed.mean()) / y.shape[1], floor))


def _finite_number(value: object) -> bool:
    try:
        return bool(np.isfinite(value))  # type: ignore[call-overload]
    except TypeError:
        return False


MAX_COORDINATE = 1e6
"""Largest coordinate magnitude :func:`cpd_register` accepts, m: farther than 1000 km from the
origin is a unit mistake, not a table, and its squared distances would overflow float32."""


def _check(points: ArrayLike, prior: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    y = float_array(points, "cpd_register: points", PerceptionError)
    x = float_array(prior, "cpd_register: prior", PerceptionError)
    if y.ndim != 2 or x.ndim != 2 or y.shape[1] != x.shape[1]:
        raise PerceptionError(f"need (M, D) points and (N, D) prior, got {y.shape} and {x.shape}")
    if len(y) == 0:
        raise PerceptionError("cpd_register needs at least one point")
    if len(x) < 2:
        raise PerceptionError(f"cpd_register needs at least 2 prior nodes, got {len(x)}")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(x))):
        raise PerceptionError("points and prior must be finite")
    far = max(float(np.abs(y).max()), float(np.abs(x).max()))
    if far > MAX_COORDINATE:
        raise PerceptionError(
            f"cpd_register: a coordinate of {far:.3g} m lies beyond {MAX_COORDINATE:.0e} m "
            "(points and prior are metres)"
        )
    return y, x


def cpd_register(
    points: ArrayLike,
    prior: ArrayLike,
    *,
    beta: float = 0.1,
    lam: float = 1000.0,
    w: float = 0.1,
    max_iter: int = 50,
    tol: float = 1e-4,
    sigma2: float | None = None,
    mu: float = 0.0,
    anchors: Mapping[int, ArrayLike] | None = None,
    anchor_weight: float = 10.0,
    dtype: DTypeLike = np.float32,
) -> CPDResult:
    """Register the prior chain ``X`` onto the points ``Y`` with non-rigid CPD.

    Args:
        points: (M, D) observed points ``Y``, m.
        prior: (N, D) nodes ``X`` of the previous frame (the mixture centroids), m.
        beta: width of the coherence kernel ``G``, m (how far the motion of one node drags its
            neighbours).
        lam: CPD's regularisation weight lambda (smoothness of the displacement field). It
            enters as ``lam * sigma2`` next to a node's posterior mass (~M/N), so in metres
            with sigma2 ~ 1e-5 m^2 it needs to be large (the default 1000) to matter.
        w: weight of the uniform outlier component, in [0, 1).
        max_iter: most EM iterations.
        tol: stop when no node moved more than this in an iteration, m.
        sigma2: initial variance, m^2; None uses CPD's data-driven initial value (cold start);
            pass the previous frame's ``CPDResult.sigma2`` to warm start.
        mu: weight of the shape-preserving second-difference term (0 disables it), in units of
            a node's average posterior mass.
        anchors: ``{node index: (D,) position}`` pinned nodes (fixed end, grasped nodes), m.
        anchor_weight: weight of each anchor, in units of a node's average posterior mass.
        dtype: float type of the (M, N) E-step arrays (float32 or float64).

    Returns:
        A :class:`CPDResult` with the registered nodes (not yet evenly spaced).

    Raises:
        PerceptionError: on wrongly shaped or non-finite inputs or bad parameters.
    """
    y64, x64 = _check(points, prior)
    try:
        ok = bool(beta > 0 and lam > 0 and 0.0 <= w < 1.0 and max_iter >= 0 and tol >= 0)
    except TypeError:
        ok = False
    if not ok:
        raise PerceptionError(
            f"bad CPD parameters: beta={beta!r:.20}, lam={lam!r:.20}, w={w!r:.20}, "
            f"max_iter={max_iter!r:.20}, tol={tol!r:.20}"
        )
    if not is_whole_number(max_iter):
        raise PerceptionError(f"max_iter must be a whole number >= 0, got {max_iter!r:.20}")
    # NaN or inf here would turn every node into NaN without a word
    for name, value in (("lam", lam), ("mu", mu), ("anchor_weight", anchor_weight)):
        if not _finite_number(value):
            raise PerceptionError(
                f"bad CPD parameters: {name} must be a finite number, got {value!r:.20}"
            )
    if sigma2 is not None and not (_finite_number(sigma2) or sigma2 == np.inf):
        raise PerceptionError(
            f"bad CPD parameters: sigma2 must be a number or None, got {sigma2!r:.20}"
        )
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = np.dtype(object)
    if dt not in (np.float32, np.float64):
        raise PerceptionError(f"dtype must be float32 or float64, got {dtype!r:.20}")
    (m, dim), n = y64.shape, x64.shape[0]
    anchor_idx = np.zeros(0, dtype=np.intp)
    anchor_pos = np.zeros((0, dim))
    if anchors:
        try:
            anchor_idx = np.asarray(list(anchors.keys()), dtype=np.intp)
            anchor_pos = np.asarray(
                [np.asarray(v, dtype=np.float64).reshape(-1) for v in anchors.values()]
            )
        except (TypeError, ValueError):
            raise PerceptionError(
                f"anchors must map node indices to ({dim},) positions, got {dict(anchors)!r:.60}"
            ) from None
        if (
            anchor_pos.shape != (len(anchor_idx), dim)
            or np.any((anchor_idx < -n) | (anchor_idx >= n))
            or not np.all(np.isfinite(anchor_pos))
        ):
            raise PerceptionError(
                f"anchors must map node indices in [-{n}, {n}) to finite ({dim},) positions"
            )
        anchor_idx = anchor_idx % n

    centre = x64.mean(axis=0)
    x = x64 - centre
    y = (y64 - centre).astype(dt)
    anchor_pos = anchor_pos - centre
    y2 = np.einsum("md,md->m", y, y, dtype=np.float64)
    # [y, |y|^2, 1] @ [T'/s2; -1/(2 s2); -|T|^2/(2 s2)] = -|y - T|^2 / (2 s2)
    y_aug = np.empty((m, dim + 2), dtype=dt)
    y_aug[:, :dim], y_aug[:, dim], y_aug[:, dim + 1] = y, y2, 1.0
    y_one = np.empty((m, dim + 1), dtype=dt)

    G = gaussian_kernel(x, beta)
    LtLG = None
    if mu > 0 and n >= 3:
        L = second_difference(n)
        LtLG = (L.T @ L) @ G
    s2 = initial_sigma2(y64, x64) if sigma2 is None else float(max(sigma2, SIGMA2_MIN))

    W = np.zeros((n, dim))
    T = x.copy()
    c_norm = (w / (1.0 - w)) * n / m if w > 0 else 0.0
    converged = False
    iterations = 0
    inlier = 0.0
    eye = np.eye(n)
    ones_n = np.ones(n, dtype=dt)
    exp_floor = -80.0 if dt == np.float32 else -700.0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        # E-step
        t_aug = np.empty((dim + 2, n))
        t_aug[:dim] = T.T / s2
        t_aug[dim] = -0.5 / s2
        t_aug[dim + 1] = -0.5 * np.einsum("nd,nd->n", T, T) / s2
        K = y_aug @ t_aug.astype(dt)  # (M, N) exponent, <= 0 up to rounding
        # exp into the denormal range is ~10x slower; those terms are negligible anyway
        np.maximum(K, exp_floor, out=K)
        np.exp(K, out=K)
        ksum = (K @ ones_n).astype(np.float64)
        c = c_norm * (2.0 * np.pi * s2) ** (dim / 2.0)
        inv = 1.0 / np.maximum(ksum + c, 1e-300)
        y_one[:, :dim] = y * inv[:, None].astype(dt)
        y_one[:, dim] = inv
        R = (K.T @ y_one).astype(np.float64)  # (N, D+1): [P Y, P1]
        PY, P1 = R[:, :dim], R[:, dim]
        pt1 = ksum * inv  # posterior of each point being explained by some node
        Np = float(pt1.sum())
        inlier = Np / m
        if Np < 1e-9:  # nothing explained: keep the current estimate
            break
        mass = Np / n
        P1a, PYa = P1.copy(), PY.copy()
        if len(anchor_idx):
            kappa = anchor_weight * mass
            np.add.at(P1a, anchor_idx, kappa)
            np.add.at(PYa, anchor_idx, kappa * anchor_pos)
        # M-step
        A = P1a[:, None] * G + (lam * s2) * eye
        if LtLG is not None:
            A += (mu * mass) * LtLG
        W = np.linalg.solve(A, PYa - P1a[:, None] * x)
        T_new = x + G @ W
        step = float(np.sqrt(np.max(np.sum((T_new - T) ** 2, axis=1))))
        T = T_new
        trPYT = float(np.sum(PY * T))
        s2 = (float(pt1 @ y2) - 2.0 * trPYT + float(P1 @ np.einsum("nd,nd->n", T, T))) / (Np * dim)
        s2 = max(s2, SIGMA2_MIN)
        if step < tol:
            converged = True
            break
    return CPDResult(
        T + centre, float(s2), iterations, converged, float(min(max(inlier, 0.0), 1.0))
    )


def equalize_spacing(nodes: NDArray[np.floating], n: int | None = None) -> NDArray[np.float64]:
    """The paper's remedy: re-sample along the registered chain to equally spaced nodes.

    Args:
        nodes: (N, D) registered chain, ordered.
        n: number of output nodes (default N).

    Returns:
        (n, D) nodes equally spaced in arc length; first and last nodes are kept.
    """
    x = float_array(nodes, "nodes", PerceptionError)
    if x.ndim != 2 or len(x) < 2:
        raise PerceptionError(f"equalize_spacing needs (N >= 2, D) nodes, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise PerceptionError("equalize_spacing: the nodes contain NaN or inf")
    if n is not None and (not is_whole_number(n) or n < 2):
        raise PerceptionError(f"equalize_spacing: n must be a whole number >= 2, got {n!r:.20}")
    return resample_polyline(x, len(x) if n is None else n)
