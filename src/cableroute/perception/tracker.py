"""Cable tracker: Reeb-graph initialisation, then CPD from frame to frame (paper Sec. IV-A2/3).

Each :meth:`CableTracker.update`:

1. Too few points (empty mask, full occlusion): a zero-confidence result; the state is kept.
2. First frame, or after a loss: :func:`~cableroute.perception.reeb.initialize_chain`.
3. Otherwise non-rigid CPD from the previous nodes (warm-started ``sigma2``, the first node
   pinned to the fixed end, optional anchors for grasped nodes), then the paper's remedy:
   re-sample to equal spacing.
4. A quality check of the new chain: fraction of the points within ``inlier_dist`` of the chain
   (``explained``), their mean distance (``residual``), chain length against the known cable
   length, first node near the fixed end, and the mean node motion since the last frame (a
   larger jump breaks CPD's small-motion assumption). If CPD fails it, the chain is
   re-initialised from the Reeb graph (``reinitialised=True``); if that fails too, the previous
   nodes are kept and the result says ``lost=True`` with a low confidence, and the next frame
   tries the Reeb graph first, then CPD from the last good nodes.
5. A cable that leaves the camera's view: given the frame's :class:`~.view.View`, a Reeb
   chain that is too short for the cable *and* whose loose end runs into the image border is
   completed with a straight guess beyond the border, along the chain's last direction, up to
   the known length. A straight line that leaves a convex view never re-enters it, so the guess
   changes nothing that the camera sees. The result counts the nodes outside the view
   (``unseen``); a chain that ends short of the cable inside the view is still refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import (
    float_array,
    is_whole_number,
    polyline_lengths,
    resample_polyline,
)
from cableroute.perception.cpd import MAX_COORDINATE, cpd_register, warm_sigma2
from cableroute.perception.pointcloud import chain_distances
from cableroute.perception.reeb import MAX_NODES, initialize_chain
from cableroute.perception.view import View


@dataclass(frozen=True, eq=False)
class TrackResult:
    """Outcome of one :meth:`CableTracker.update`.

    Attributes:
        nodes: (N, 3) chain from the fixed end, table frame, m (the previous nodes when ``lost``;
            all NaN when nothing was ever tracked).
        confidence: in [0, 1]; below ~0.3 treat the nodes as stale.
        reinitialised: the nodes come from the Reeb graph (first frame or recovery).
        lost: neither CPD nor the Reeb graph gave an acceptable chain this frame.
        message: what happened, one line.
        explained: fraction of the points within ``inlier_dist`` of the chain.
        residual: mean distance of those points to the chain, m.
        length: chain length, m.
        iterations: CPD iterations run (0 when CPD did not run).
        unseen: nodes outside the camera's view (0 without a view test); their positions are
            a guess (see the module docstring, step 5).
        visible_length: length of the chain's part the points support when it was completed
            beyond the view, else the chain length, m.
    """

    nodes: NDArray[np.float64]
    confidence: float
    reinitialised: bool
    lost: bool
    message: str
    explained: float = 0.0
    residual: float = float("nan")
    length: float = float("nan")
    iterations: int = 0
    unseen: int = 0
    visible_length: float = float("nan")


def _check_anchors(anchors: Mapping[int, ArrayLike] | None) -> None:
    """Refuse anchors CPD cannot use (checked on every frame, not only those CPD runs on)."""
    if not anchors:
        return
    for k, v in dict(anchors).items():
        try:
            pos = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            pos = np.full(0, np.nan)
        if not is_whole_number(k) or pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise PerceptionError(
                f"anchors must map node indices to finite (3,) positions, got {k!r:.20}: {v!r:.60}"
            )


def _nearest_distance(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """(len(a),) distance from each row of ``a`` to its nearest row of ``b``."""
    c = a.mean(axis=0)
    a, b = (a - c).astype(np.float32), (b - c).astype(np.float32)
    d2 = (a * a).sum(1)[:, None] - 2.0 * (a @ b.T) + (b * b).sum(1)[None, :]
    return np.sqrt(np.maximum(d2.min(axis=1), 0.0)).astype(np.float64)


@dataclass(frozen=True)
class _Quality:
    ok: bool
    confidence: float
    explained: float
    residual: float
    length: float
    reason: str


@dataclass(eq=False)
class CableTracker:
    """Tracks one cable clamped at ``fixed_end`` through a sequence of point clouds.

    Attributes:
        fixed_end: (3,) clamped end of the cable (on its centre line), table frame, m.
        cable_length: known cable length, m (None skips the length check).
        n_nodes: number of nodes N.
        beta, lam, w, max_iter, tol, mu, anchor_weight: CPD parameters
            (see :func:`~cableroute.perception.cpd.cpd_register`).
        pin_fixed_end: pin node 0 to ``fixed_end`` during CPD.
        inlier_dist: a point within this distance of the chain is explained, m.
        min_explained: smallest acceptable explained fraction.
        max_residual: largest acceptable mean distance of explained points, m.
        length_band: acceptable chain length / ``cable_length`` range.
        max_start_error: largest acceptable distance of node 0 from ``fixed_end``, m.
        max_mean_step: largest acceptable mean node motion between frames, m.
        min_points: fewer valid points than this give a zero-confidence result.
        sigma2_min_init: floor of the warm-start variance, m^2.
        axis_offset: distance from the centroid of the visible surface to the cable's centre
            line, m, removed from the points' z before tracking (a camera above the table sees
            the top of the cable: about ``2 / pi * radius``; 0 tracks the visible surface).
        tip_quantile: quantile of the points beyond the last CPD node that sets the loose end
            (see ``_extend_tip``).
        quality_points: the quality check uses every k-th point, k chosen to keep at most this
            many.
        view_probe: a chain's loose end runs into the image border when the point this far
            beyond it, along its last direction, is out of view, m.
        min_visible: a chain completed beyond the view must itself cover at least this fraction
            of ``cable_length``.
        reeb: extra keyword arguments for
            :func:`~cableroute.perception.reeb.initialize_chain`.
    """

    fixed_end: ArrayLike
    cable_length: float | None = None
    n_nodes: int = 50
    beta: float = 0.1
    lam: float = 1000.0
    w: float = 0.1
    max_iter: int = 20
    tol: float = 5e-4
    mu: float = 0.5
    anchor_weight: float = 10.0
    pin_fixed_end: bool = True
    inlier_dist: float = 0.015
    min_explained: float = 0.7
    max_residual: float = 0.008
    length_band: tuple[float, float] = (0.8, 1.2)
    max_start_error: float = 0.03
    max_mean_step: float = 0.05
    min_points: int = 20
    sigma2_min_init: float = 1e-5
    axis_offset: float = 0.0
    tip_quantile: float = 0.9
    quality_points: int = 1000
    view_probe: float = 0.02
    min_visible: float = 0.3
    reeb: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        fe = np.asarray(self.fixed_end, dtype=np.float64).reshape(-1)
        if fe.shape != (3,) or not np.all(np.isfinite(fe)):
            raise PerceptionError(f"fixed_end must be a finite (3,) position, got {self.fixed_end}")
        self.fixed_end = fe
        n = self.n_nodes
        if not is_whole_number(n) or not 3 <= n <= MAX_NODES:
            raise PerceptionError(
                f"n_nodes must be a whole number in 3..{MAX_NODES}, got {n!r:.20}"
            )
        length = self.cable_length
        if length is not None and (
            isinstance(length, bool)
            or not isinstance(length, int | float | np.integer | np.floating)
            or not length > 0
        ):
            raise PerceptionError(f"cable_length must be positive, got {length!r:.20}")
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the tracked chain; the next update initialises from the Reeb graph."""
        self._nodes: NDArray[np.float64] | None = None
        self._sigma2: float | None = None
        self._lost = False

    @property
    def nodes(self) -> NDArray[np.float64] | None:
        """(N, 3) last accepted chain (a copy), or None before the first success."""
        return None if self._nodes is None else self._nodes.copy()

    @property
    def sigma2(self) -> float | None:
        """CPD variance of the last accepted frame, m^2."""
        return self._sigma2

    # ----------------------------------------------------------------- update
    def update(
        self,
        points: ArrayLike,
        *,
        anchors: Mapping[int, ArrayLike] | None = None,
        view: View | None = None,
    ) -> TrackResult:
        """Estimate the chain from this frame's cable points.

        Args:
            points: (M, 3) cable points, table frame, m (rows that are not finite or lie
                beyond :data:`~cableroute.perception.cpd.MAX_COORDINATE` are dropped).
            anchors: ``{node index: (3,) position}`` of nodes known this frame (e.g. held by a
                gripper), table frame, m; used as CPD anchors.
            view: what the camera sees this frame; lets a chain that runs out of the image be
                completed beyond it and a hidden gap be bridged, and counts the unseen nodes.

        Returns:
            A :class:`TrackResult`.

        Raises:
            PerceptionError: if ``points`` is not an (M, 3) array, or an anchor is not a node
                index with a finite (3,) position.
        """
        pts = float_array(points, "points", PerceptionError)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise PerceptionError(f"points must be an (M, 3) array, got shape {pts.shape}")
        _check_anchors(anchors)
        pts = pts[np.all(np.abs(pts) <= MAX_COORDINATE, axis=1)]  # NaN and inf fail too
        if self.axis_offset:
            pts = pts - np.array([0.0, 0.0, self.axis_offset])
        if len(pts) < self.min_points:
            return self._stale(f"too few points ({len(pts)} < {self.min_points}); state kept")

        if self._nodes is None or self._lost:
            res, reeb_why = self._try_reeb(pts, "initialised", view)
            if res is not None:
                return res
            if self._nodes is not None:  # lost before: CPD from the last good chain
                res, _ = self._try_cpd(pts, anchors, view)
                if res is not None:
                    return res
            return self._mark_lost(f"Reeb-graph initialisation failed ({reeb_why})")

        res, why = self._try_cpd(pts, anchors, view)
        if res is not None:
            return res
        res, reeb_why = self._try_reeb(pts, f"re-initialised ({why})", view)
        if res is not None:
            return res
        return self._mark_lost(
            f"CPD check failed ({why}) and Reeb-graph initialisation failed ({reeb_why})"
        )

    # --------------------------------------------------------------- helpers
    def _stale(self, message: str) -> TrackResult:
        if self._nodes is None:
            return TrackResult(np.full((self.n_nodes, 3), np.nan), 0.0, False, True, message)
        return TrackResult(self._nodes.copy(), 0.0, False, self._lost, message)

    def _mark_lost(self, message: str) -> TrackResult:
        self._lost = True
        if self._nodes is None:
            return TrackResult(np.full((self.n_nodes, 3), np.nan), 0.0, False, True, message)
        return TrackResult(self._nodes.copy(), 0.05, False, True, message + "; kept previous nodes")

    def _accept(self, nodes: NDArray[np.float64], sigma2: float | None) -> None:
        self._nodes = nodes
        self._sigma2 = sigma2
        self._lost = False

    def _try_reeb(
        self, pts: NDArray[np.float64], what: str, view: View | None
    ) -> tuple[TrackResult | None, str]:
        """The chain initialised from the Reeb graph, or (None, why it was not accepted)."""
        opts = {"expected_length": self.cable_length, **self.reeb}
        r = initialize_chain(pts, self.fixed_end, n_nodes=self.n_nodes, view=view, **opts)
        nodes, message = r.nodes, r.message
        completed = self._complete_beyond_view(nodes, view)
        if completed is not None:
            nodes = completed
            message = (
                f"chain of {r.length:.3f} m runs out of view; completed to the "
                f"{self.cable_length:.3f} m cable beyond the image border"
            )
        elif not r.ok:
            return None, r.message
        q = self._quality(pts, nodes, previous=None)
        if not q.ok:
            return None, q.reason
        self._accept(nodes, None)
        result = TrackResult(
            nodes.copy(),
            q.confidence,
            True,
            False,
            f"{what} from the Reeb graph: {message}",
            q.explained,
            q.residual,
            q.length,
            0,
            *self._view_stats(nodes, view),
        )
        return result, ""

    def _complete_beyond_view(
        self, nodes: NDArray[np.float64], view: View | None
    ) -> NDArray[np.float64] | None:
        """The chain completed beyond the image border (step 5), or None where that does not
        apply: no view test or known length, a chain long enough already, or one that ends
        short of the cable inside the view."""
        if view is None or self.cable_length is None or not np.all(np.isfinite(nodes)):
            return None
        arc = polyline_lengths(nodes)
        missing = self.cable_length - float(arc[-1])
        if missing <= (1.0 - self.length_band[0]) * self.cable_length:
            return None
        if arc[-1] < self.min_visible * self.cable_length:
            return None
        # the last direction over about one probe length, in the table plane
        k = min(int(np.searchsorted(arc, arc[-1] - self.view_probe)), len(nodes) - 2)
        u = nodes[-1] - nodes[k]
        u[2] = 0.0
        norm = float(np.linalg.norm(u))
        if norm < 1e-6:
            return None
        u /= norm
        if bool(view.contains((nodes[-1] + self.view_probe * u)[None, :])[0]):
            return None  # the chain ends inside the view: the cable is not all there
        tail = nodes[-1] + np.linspace(0.0, missing, 10)[1:, None] * u
        return resample_polyline(np.vstack([nodes, tail]), self.n_nodes)

    @staticmethod
    def _view_stats(nodes: NDArray[np.float64], view: View | None) -> tuple[int, float]:
        """(nodes out of view, length of the segments between two nodes in view, m)."""
        seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        if view is None:
            return 0, float(seg.sum())
        seen = np.asarray(view.contains(nodes), dtype=bool)
        return int(np.count_nonzero(~seen)), float(seg[seen[:-1] & seen[1:]].sum())

    def _try_cpd(
        self,
        pts: NDArray[np.float64],
        anchors: Mapping[int, ArrayLike] | None,
        view: View | None,
    ) -> tuple[TrackResult | None, str]:
        assert self._nodes is not None
        prior = self._nodes
        sigma2 = warm_sigma2(pts, prior, self._sigma2, w=self.w, floor=self.sigma2_min_init)
        pins: dict[int, ArrayLike] = {}
        if self.pin_fixed_end:
            pins[0] = self.fixed_end
        if anchors:
            pins.update({int(k) % self.n_nodes: v for k, v in anchors.items()})
        r = cpd_register(
            pts,
            prior,
            beta=self.beta,
            lam=self.lam,
            w=self.w,
            max_iter=self.max_iter,
            tol=self.tol,
            sigma2=sigma2,
            mu=self.mu,
            anchors=pins or None,
            anchor_weight=self.anchor_weight,
        )
        nodes = resample_polyline(self._extend_tip(pts, r.nodes), self.n_nodes)
        q = self._quality(pts, nodes, previous=prior)
        if not q.ok:
            return None, q.reason
        self._accept(nodes, r.sigma2)
        return (
            TrackResult(
                nodes.copy(),
                q.confidence,
                False,
                False,
                f"tracked by CPD in {r.iterations} iterations",
                q.explained,
                q.residual,
                q.length,
                r.iterations,
                *self._view_stats(nodes, view),
            ),
            "",
        )

    def _extend_tip(
        self, pts: NDArray[np.float64], nodes: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Move the loose end out to where the points end.

        A mixture centroid sits inside the points it explains, so CPD's last node lies about
        half a node spacing short of the tip, and re-sampling would spread that shortfall
        along the whole chain. The points near the chain's end that lie beyond the last node
        (projected on the last segment's direction) give the tip: their ``tip_quantile``
        projection, capped at one node spacing and at the known cable length. Points nearer to
        the rest of the chain than to the last node are not the tip's.
        """
        u = nodes[-1] - nodes[-2]
        spacing = float(np.linalg.norm(u))
        if spacing < 1e-9:
            return nodes
        u = u / spacing
        rel = pts - nodes[-1]
        along = rel @ u
        across = np.linalg.norm(rel - along[:, None] * u, axis=1)
        cand = (along > 0.0) & (along < 2.0 * spacing) & (across < self.inlier_dist)
        if cand.sum() < 3:
            return nodes
        # only points that belong to the tip: not nearer to another part of the chain (the loose
        # end touching the cable elsewhere must not pull it along that strand)
        own = np.linalg.norm(rel[cand], axis=1)
        other = chain_distances(pts[cand], nodes[:-2])
        beyond = along[cand][own < other]
        if len(beyond) < 3:
            return nodes
        ext = min(float(np.quantile(beyond, self.tip_quantile)), spacing)
        if self.cable_length is not None:  # never beyond the known length
            ext = min(ext, max(self.cable_length - float(polyline_lengths(nodes)[-1]), 0.0))
        if ext <= 1e-4:
            return nodes
        return np.vstack([nodes, nodes[-1] + ext * u])

    def _quality(
        self,
        pts: NDArray[np.float64],
        nodes: NDArray[np.float64],
        previous: NDArray[np.float64] | None,
    ) -> _Quality:
        # the check's statistics need no more than ~1000 points (standard error ~1.5 %)
        pts = pts[:: -(-len(pts) // self.quality_points)]
        d = chain_distances(pts, nodes)
        inl = d <= self.inlier_dist
        explained = float(inl.mean())
        residual = float(d[inl].mean()) if inl.any() else float("inf")
        length = float(polyline_lengths(nodes)[-1])
        start_err = float(np.linalg.norm(nodes[0] - self.fixed_end))
        reasons = []
        if explained < self.min_explained:
            reasons.append(f"explained {explained:.2f} < {self.min_explained}")
        if residual > self.max_residual:
            reasons.append(f"residual {residual * 1e3:.1f} mm > {self.max_residual * 1e3:.1f} mm")
        ratio = 1.0
        if self.cable_length is not None:
            ratio = length / self.cable_length
            lo, hi = self.length_band
            if not lo <= ratio <= hi:
                reasons.append(f"length ratio {ratio:.2f} outside [{lo}, {hi}]")
        if start_err > self.max_start_error:
            reasons.append(f"first node {start_err * 1e3:.0f} mm from the fixed end")
        if previous is not None:
            step = float(np.linalg.norm(nodes - previous, axis=1).mean())
            if step > self.max_mean_step:
                reasons.append(
                    f"mean node motion {step * 1e3:.0f} mm > {self.max_mean_step * 1e3:.0f} mm"
                )
        # node support: share of nodes with a point near them (low under occlusion)
        support = float(np.mean(_nearest_distance(nodes, pts) <= self.inlier_dist))
        conf = (
            np.clip(explained, 0.0, 1.0)
            * np.clip(1.0 - residual / (2.0 * self.max_residual), 0.0, 1.0) ** 0.5
            * np.clip(1.0 - abs(ratio - 1.0) / 0.4, 0.0, 1.0)
            * (0.5 + 0.5 * support)
        )
        ok = not reasons
        conf = float(conf) if ok else float(min(conf, 0.2))
        return _Quality(ok, conf, explained, residual, length, "; ".join(reasons))
