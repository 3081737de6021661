"""Cable initialisation from a point cloud with a multi-resolution Reeb graph (paper Sec. IV-A2).

The chain of nodes is built in five steps:

1. **Fine clusters.** The points are grouped into fine voxels (``fine_voxel``, 1 cm by
   default). Voxels holding far fewer points than the median voxel are dropped: isolated outlier
   points and sparse speckle never fill a voxel the way a cable does.
2. **Neighbourhood graph with gap bridging.** Fine cluster centres closer than
   ``connect_radius`` are joined. The connected components that remain (a cable split by an
   occluder, outlier blobs) are joined by a minimum spanning tree over bridges of at most
   ``max_gap`` between *strand ends* (the clusters near the two extremities of each component,
   found by a double sweep over its spanning tree) that leave each end within
   ``max_bridge_angle_deg`` of the strand's outward direction, both taken in the table plane
   (x, y): where the mask spills onto a post that hides the cable, the strand's end climbs
   the post's side, and a 3-D direction would point up, away from the cable's continuation.
   An MST adds the shortest bridges and never a loop; the end/direction test keeps a gap from being bridged sideways to a
   parallel strand of the same cable. Bridges never merge into a coarse node (step 3), so each
   bridged gap is an edge of the Reeb graph whose length the path search pays for. Given the
   camera's :class:`~cableroute.perception.view.View`, a gap that something above the table
   hides along its whole length (a robot arm holding the cable) is bridged up to
   ``max_hidden_gap`` and may bend out of line, and a fixed end hidden the same way gets a
   cluster of its own, joined to the nearest cluster that a hidden segment reaches.
3. **Reeb graph.** The Morse function is the geodesic distance from the fixed end along that
   graph (Dijkstra from the cluster nearest the known fixed end). Its level sets, sliced every
   ``voxel`` metres (0.05 m, as in the paper), are split into connected components; each
   component is one coarse node (the coarse resolution: topology and order) and two coarse
   nodes are adjacent when a graph edge joins them. Slicing the geodesic distance rather than
   space keeps two nearby strands of the cable (a U turn, an S) apart, which a plain 5 cm voxel
   grid would merge. For a cable that does not touch itself the Reeb graph is a path; outlier
   blobs that survived step 1 and were bridged in step 2 appear as short side branches.
4. **One smooth path.** A beam search over paths of the coarse graph, starting at the
   coarse node of the fixed end, maximises the cable length covered (points of the visited
   nodes divided by the points per metre) minus ``w_gap`` times the length of each bridged gap
   it crosses minus ``w_angle * voxel * (theta / pi) ** 2`` per turn of ``theta`` rad. Side
   branches cover little and cost a turn and a jump, so they are left out; where the cable
   touches itself the angle term prefers going straight on. A path visits each coarse node
   once, except a junction, which it may pass twice: a cable that crosses itself passes its
   crossing on the way into the loop and again on the way out. Where the strand on top is
   lifted clear of the one below, the graph has a dead end just before the crossing; a dead
   end may jump, at a gap's cost, to a coarse node within ``max_gap`` ahead of it. A search
   over paths was chosen over an MST plus longest path because it scores turns and gaps
   directly and handles loops; the Reeb graph has only tens of nodes, so a beam of 32 paths
   is cheap and, with the gain concentrated on the cable, in practice finds the best path.
5. **Refinement (the fine resolution).** The fine clusters of the chosen coarse nodes are
   ordered by their arc-length position on the coarse path (projected on the path segments
   next to their own coarse node; a node passed twice gives each cluster to the nearer pass,
   or to both at the crossing itself), and a local-linear kernel regression of position on arc length
   (bandwidth ``smoothing``) gives a smooth centre line without end bias. The fixed end is put
   first, and the line is resampled to ``n_nodes`` equally spaced nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree
from scipy.spatial import cKDTree

from cableroute.core.errors import PerceptionError
from cableroute.core.geometry import is_whole_number, polyline_lengths, resample_polyline
from cableroute.perception.pointcloud import chain_distances, voxel_labels
from cableroute.perception.view import View, segment_hidden

MAX_NODES = 10_000
"""Most chain nodes the initialiser and tracker make (the paper uses 50; 10**9 would exhaust
memory instead of failing)."""

HIDDEN_FRACTION = 0.8
"""A gap longer than ``max_gap`` is bridged only where the view hides this much of it."""


@dataclass(frozen=True, eq=False)
class ReebResult:
    """Outcome of :func:`initialize_chain`.

    Attributes:
        nodes: (n_nodes, D) chain ordered from the fixed end, table frame, m; all NaN when
            no chain was found (a chain refused as too short keeps its nodes).
        ok: whether an acceptable chain was found.
        message: what happened, one line.
        coverage: fraction of the input points within ``inlier_dist`` of the chain, in [0, 1].
        length: chain length, m (0 when no chain was found).
        expected_length: the cable length the chain was checked against, m (None: none).
        length_coverage: ``length / expected_length`` (NaN without an expected length).
        too_short: the chain covers less than ``min_length_coverage`` of the cable: refused.
        confidence: in [0, 1]; 0 unless ``ok``. The point coverage, times the length
            coverage (capped at 1) when the cable length is known.
        n_clusters: fine clusters kept after the density filter.
        n_coarse: coarse Reeb-graph nodes.
        n_path: coarse nodes on the chosen path.
        gaps_bridged: bridges added between disconnected parts.
    """

    nodes: NDArray[np.float64]
    ok: bool
    message: str
    coverage: float = 0.0
    length: float = 0.0
    n_clusters: int = 0
    n_coarse: int = 0
    n_path: int = 0
    gaps_bridged: int = 0
    expected_length: float | None = None
    length_coverage: float = float("nan")
    too_short: bool = False
    confidence: float = 0.0


def _fail(n_nodes: int, dim: int, message: str, **diag: float | int) -> ReebResult:
    return ReebResult(np.full((n_nodes, dim), np.nan), False, message, **diag)  # type: ignore[arg-type]


def _union_find_mst(
    n: int, pairs: NDArray[np.intp], weights: NDArray[np.float64]
) -> NDArray[np.intp]:
    """Kruskal: indices into ``pairs`` of a minimum spanning forest over ``n`` vertices."""
    parent = np.arange(n)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    chosen = []
    for k in np.argsort(weights, kind="stable"):
        a, b = find(int(pairs[k, 0])), find(int(pairs[k, 1]))
        if a != b:
            parent[a] = b
            chosen.append(k)
    return np.asarray(chosen, dtype=np.intp)


def _strand_ends(
    centres: NDArray[np.float64],
    tree_graph: csr_matrix,
    comp: NDArray[np.intp],
    end_radius: float,
    direction_length: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Clusters near the two geodesic extremities (tips) of each component, and the direction
    pointing out of their tip.

    The tips are found by a double sweep on the component's minimum spanning tree (farthest
    cluster from a seed, then farthest from that); the clusters within ``end_radius`` of a tip
    along the tree form its end. The outward direction points from the centroid of the
    component's clusters within ``direction_length`` (Euclidean) of the end's centroid to that
    centroid, in the table plane (the first two coordinates); blobs too compact for a
    direction get none (zero vector).
    """
    n_comp = int(comp.max()) + 1
    _, seeds = np.unique(comp, return_index=True)  # first cluster of each component

    def farthest(indices: NDArray[np.intp]) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        dist = dijkstra(tree_graph, directed=False, indices=indices, min_only=True)
        order = np.lexsort((dist, comp))  # by component, then distance
        last = np.r_[comp[order][1:] != comp[order][:-1], True]
        far = np.empty(n_comp, dtype=np.intp)
        far[comp[order][last]] = order[last]
        return dist, far

    _, tip1 = farthest(seeds)
    d1, tip2 = farthest(tip1)
    d2, _ = farthest(tip2)
    is_end = (d1 <= end_radius) | (d2 <= end_radius)
    plane = centres[:, :2]
    direction = np.zeros_like(plane)
    ctree = cKDTree(centres)
    for d, other in ((d1, d2), (d2, d1)):
        mine = (d <= end_radius) & (d <= other)
        for c in np.unique(comp[mine]):
            sel = mine & (comp == c)
            tip = centres[sel].mean(axis=0)
            near = np.asarray(ctree.query_ball_point(tip, direction_length), dtype=np.intp)
            near = near[comp[near] == c]
            out = plane[sel].mean(axis=0) - plane[near].mean(axis=0)
            norm = float(np.linalg.norm(out))
            if norm > 0.25 * direction_length:  # long enough to have a direction
                direction[sel] = out / norm
    return is_end, direction


def _bridge_components(
    centres: NDArray[np.float64],
    edges: NDArray[np.intp],
    max_gap: float,
    end_radius: float,
    max_bridge_angle: float,
    view: View | None = None,
    max_hidden_gap: float = 0.0,
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Bridge occlusion gaps: join components by their shortest end-to-end links (<= max_gap,
    or <= max_hidden_gap where ``view`` shows something in front of the whole link) that leave
    each end within ``max_bridge_angle`` of its outward direction (in the table plane), as an
    MST over components (so bridging never adds a loop and never links the middle of a
    strand).

    Returns:
        The edges with the bridges appended last, and each bridge's cost length for the path
        search: its length, times the fraction of it the view sees for a hidden one (a gap
        the view explains is not missing cable).
    """
    n = centres.shape[0]
    none = np.zeros(0)
    lengths = np.linalg.norm(centres[edges[:, 0]] - centres[edges[:, 1]], axis=1)
    graph = coo_matrix((np.maximum(lengths, 1e-9), (edges[:, 0], edges[:, 1])), shape=(n, n))
    n_comp, comp = connected_components(graph, directed=False)
    if n_comp <= 1 or max_gap <= 0:
        return edges, none
    is_end, outward = _strand_ends(
        centres, minimum_spanning_tree(graph).tocsr(), comp, end_radius, 4.0 * end_radius
    )
    ends = np.flatnonzero(is_end)
    if len(ends) < 2:
        return edges, none
    reach = max(max_gap, max_hidden_gap) if view is not None else max_gap
    cand = cKDTree(centres[ends]).query_pairs(reach, output_type="ndarray").reshape(-1, 2)
    cand = ends[cand]
    cand = cand[comp[cand[:, 0]] != comp[cand[:, 1]]]
    if len(cand) == 0:
        return edges, none
    vec = centres[cand[:, 1]] - centres[cand[:, 0]]
    dist = np.linalg.norm(vec, axis=1)
    flat = vec[:, :2]
    flat_dist = np.linalg.norm(flat, axis=1)
    # a gap the view shows hidden (behind an arm) may be longer and bend out of line
    frac = np.zeros(len(cand))
    if view is not None:
        frac = np.array([segment_hidden(view, centres[a], centres[b]) for a, b in cand])
    hidden = frac >= HIDDEN_FRACTION
    unit = flat / np.maximum(flat_dist, 1e-12)[:, None]
    cos_max = np.cos(max_bridge_angle)
    # a zero outward direction (isolated cluster) accepts any bridge
    ok_a = (np.einsum("kd,kd->k", unit, outward[cand[:, 0]]) >= cos_max) | ~np.any(
        outward[cand[:, 0]], axis=1
    )
    ok_b = (np.einsum("kd,kd->k", -unit, outward[cand[:, 1]]) >= cos_max) | ~np.any(
        outward[cand[:, 1]], axis=1
    )
    ok = hidden | ((dist <= max_gap) & ok_a & ok_b)
    cost = np.where(hidden, dist * (1.0 - frac), dist)[ok]
    cand, dist = cand[ok], dist[ok]
    if len(cand) == 0:
        return edges, none
    # shortest candidate per pair of components
    ca, cb = np.sort(np.stack([comp[cand[:, 0]], comp[cand[:, 1]]], axis=1), axis=1).T
    key = ca.astype(np.int64) * n_comp + cb
    order = np.lexsort((dist, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    best = order[first]
    chosen = _union_find_mst(n_comp, np.stack([ca[best], cb[best]], axis=1), dist[best])
    bridges = cand[best[chosen]]
    return np.concatenate([edges, bridges], axis=0), cost[best[chosen]]


def _add_crossing_jumps(
    centroids: NDArray[np.float64],
    adjacency: list[list[int]],
    gaps: dict[tuple[int, int], float],
    first: int,
    max_gap: float,
    max_angle: float,
) -> None:
    """Let a strand that stops short of another strand jump onto it (in place).

    Where the cable crosses over itself, the strand on top may be lifted clear of the one
    below or hide part of it, so the coarse graph has a dead end (a node with one neighbour)
    just before the crossing and the cable goes on from the middle of the other strand, which
    end-to-end bridging never links. Each dead end (not the fixed end's node) gets a jump edge
    to every coarse node within ``max_gap`` that lies within ``max_angle`` of its outward
    direction; the path search pays for a jump as for a bridged gap, so a jump is taken only
    where it leads on to cable that the path would otherwise leave out.
    """
    leaves = [i for i, nb in enumerate(adjacency) if len(nb) == 1 and i != first]
    if not leaves:
        return
    tree = cKDTree(centroids)
    cos_max = np.cos(max_angle)
    for leaf in leaves:
        out = centroids[leaf] - centroids[adjacency[leaf][0]]
        norm = float(np.linalg.norm(out))
        if norm < 1e-9:
            continue
        out /= norm
        for j in tree.query_ball_point(centroids[leaf], max_gap):
            if j == leaf or j in adjacency[leaf]:
                continue
            vec = centroids[j] - centroids[leaf]
            dist = float(np.linalg.norm(vec))
            if dist < 1e-9 or vec @ out < cos_max * dist:
                continue
            adjacency[leaf].append(int(j))
            adjacency[j].append(leaf)
            key = (min(leaf, int(j)), max(leaf, int(j)))
            gaps[key] = max(gaps.get(key, 0.0), dist)


def _hidden_link(
    centres: NDArray[np.float64], start: int, view: View, max_gap: float
) -> int | None:
    """The cluster nearest to ``centres[start]`` (within ``max_gap``) that a hidden segment
    joins to it: where the cable comes out from under whatever hides the fixed end."""
    dist = np.linalg.norm(centres - centres[start], axis=1)
    for k in np.argsort(dist):
        if k == start:
            continue
        if dist[k] > max_gap:
            return None
        if segment_hidden(view, centres[start], centres[k]) >= HIDDEN_FRACTION:
            return int(k)
    return None


def _beam_path(
    start: int,
    centroids: NDArray[np.float64],
    gain: NDArray[np.float64],
    adjacency: list[list[int]],
    gaps: dict[tuple[int, int], float],
    prev_point: NDArray[np.float64] | None,
    *,
    spacing: float,
    w_gap: float,
    w_angle: float,
    beam: int,
) -> list[int]:
    """Best path from ``start`` (see the module docstring for the score).

    A path visits each coarse node once, except a junction (three or more neighbours), which
    it may pass twice: a cable that crosses itself goes through the crossing's node on the way
    into its loop and again on the way out. A second pass adds no gain, and it may not go
    straight back where it came from.
    """

    def turn_cost(
        a: NDArray[np.float64] | None, b: NDArray[np.float64], c: NDArray[np.float64]
    ) -> float:
        if a is None:
            return 0.0
        u, v = b - a, c - b
        nu, nv = np.linalg.norm(u), np.linalg.norm(v)
        if nu < 1e-9 or nv < 1e-9:
            return 0.0
        theta = float(np.arccos(np.clip(u @ v / (nu * nv), -1.0, 1.0)))
        return w_angle * spacing * (theta / np.pi) ** 2

    junction = [len(nb) >= 3 for nb in adjacency]
    states: list[tuple[float, list[int]]] = [(float(gain[start]), [start])]
    best_score, best_path = states[0]
    while states:
        grown: list[tuple[float, list[int]]] = []
        for score, path in states:
            last = path[-1]
            before = centroids[path[-2]] if len(path) > 1 else prev_point
            for nxt in adjacency[last]:
                times = path.count(nxt)
                if times and not (times == 1 and junction[nxt]):
                    continue
                if len(path) > 1 and nxt == path[-2]:
                    continue
                gap = gaps.get((min(last, nxt), max(last, nxt)), 0.0)
                s = (
                    score
                    + (0.0 if times else gain[nxt])
                    - w_gap * gap
                    - turn_cost(before, centroids[last], centroids[nxt])
                )
                grown.append((s, [*path, nxt]))
        grown.sort(key=lambda sp: -sp[0])
        states = grown[:beam]
        if states and states[0][0] > best_score:
            best_score, best_path = states[0]
    return best_path


def _arc_positions(
    pts: NDArray[np.float64], owner: NDArray[np.intp], path_pts: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Arc-length position of each point on ``path_pts``, projecting each point only on the two
    segments around its own path vertex ``owner`` (end segments extrapolated), and the
    distance of the point from those segments."""
    seg = np.diff(path_pts, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    seg_len = np.maximum(seg_len, 1e-12)
    s0 = polyline_lengths(path_pts)[:-1]
    n_seg = seg.shape[0]
    best_t = np.zeros(len(pts))
    best_d = np.full(len(pts), np.inf)
    for offset in (-1, 0):
        k = np.clip(owner + offset, 0, n_seg - 1)
        a, d, ln = path_pts[k], seg[k], seg_len[k]
        t = np.einsum("md,md->m", pts - a, d) / ln**2
        lo = np.where(k == 0, -np.inf, 0.0)
        hi = np.where(k == n_seg - 1, np.inf, 1.0)
        t = np.clip(t, lo, hi)
        dist = np.linalg.norm(pts - a - t[:, None] * d, axis=1)
        better = dist < best_d
        best_d[better] = dist[better]
        best_t[better] = s0[k[better]] + t[better] * ln[better]
    return best_t, best_d


def _order_on_path(
    centres: NDArray[np.float64],
    weights: NDArray[np.float64],
    coarse: NDArray[np.intp],
    path: list[int],
    path_pts: NDArray[np.float64],
    share_dist: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The fine clusters of the path's coarse nodes with their arc positions: (points, weights,
    arc positions). A cluster of a node the path passes twice (a self-crossing) goes to the
    pass whose segments lie nearer, and to both where both lie within ``share_dist`` (the
    crossing itself, where the cable is at two places of its length)."""
    visits: dict[int, list[int]] = {}
    for i, c in enumerate(path):
        visits.setdefault(int(c), []).append(i)
    idx_all, t_all, d_all, pass_all = [], [], [], []
    for k in range(max(len(v) for v in visits.values())):
        rank = np.full(int(coarse.max()) + 1, -1, dtype=np.intp)
        for c, v in visits.items():
            rank[c] = v[min(k, len(v) - 1)]
        idx = np.flatnonzero((coarse >= 0) & (rank[np.maximum(coarse, 0)] >= 0))
        if k:  # only the nodes passed more than once have a second copy
            twice = np.array([len(visits.get(int(c), [])) > k for c in coarse[idx]], dtype=bool)
            idx = idx[twice]
        t, d = _arc_positions(centres[idx], rank[coarse[idx]], path_pts)
        idx_all.append(idx)
        t_all.append(t)
        d_all.append(d)
        pass_all.append(np.full(len(idx), k))
    idx, t, d = np.concatenate(idx_all), np.concatenate(t_all), np.concatenate(d_all)
    nearest = np.full(len(centres), np.inf)
    np.minimum.at(nearest, idx, d)
    keep = (d <= nearest[idx] + 1e-12) | (d <= share_dist)
    return centres[idx[keep]], weights[idx[keep]], t[keep]


def _local_linear(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    weight: NDArray[np.float64],
    grid: NDArray[np.float64],
    bandwidth: float,
) -> NDArray[np.float64]:
    """Local-linear Gaussian-kernel regression of x (J, D) on t (J,) evaluated at ``grid``.

    Grid points with little kernel mass (inside a gap of the data) are dropped from the output.
    """
    dt = t[None, :] - grid[:, None]
    k = weight[None, :] * np.exp(-0.5 * (dt / bandwidth) ** 2)
    s0, s1, s2 = k.sum(1), (k * dt).sum(1), (k * dt * dt).sum(1)
    t0, t1 = k @ x, (k * dt) @ x
    den = s0 * s2 - s1 * s1
    safe = den > 1e-12 * np.maximum(s0 * s2, 1e-300)
    out = t0 / np.maximum(s0, 1e-300)[:, None]
    out[safe] = (s2[safe, None] * t0[safe] - s1[safe, None] * t1[safe]) / den[safe, None]
    # inside a gap the fit would extrapolate from one side: leave it out, the line jumps across
    supported = s0 >= 0.1 * float(np.median(s0))
    supported[[0, -1]] |= ~supported.any()
    return out[supported]


def initialize_chain(
    points: ArrayLike,
    fixed_end: ArrayLike,
    *,
    n_nodes: int = 50,
    voxel: float = 0.05,
    fine_voxel: float = 0.01,
    connect_radius: float | None = None,
    max_gap: float = 0.10,
    max_bridge_angle_deg: float = 75.0,
    max_start_dist: float = 0.08,
    min_cluster_frac: float = 0.25,
    w_gap: float = 1.0,
    w_angle: float = 1.0,
    smoothing: float | None = None,
    beam: int = 32,
    min_points: int = 20,
    min_length: float = 0.05,
    inlier_dist: float = 0.015,
    include_fixed_end: bool = True,
    expected_length: float | None = None,
    min_length_coverage: float = 0.5,
    view: View | None = None,
    max_hidden_gap: float = 0.3,
) -> ReebResult:
    """Initialise the cable chain from its point cloud (multi-resolution Reeb graph).

    Args:
        points: (M, D) cable points, table frame, m (D = 3, or 2 for planar tests).
        fixed_end: (D,) position of the clamped end, table frame, m; the chain starts there.
        n_nodes: number of output nodes, >= 2.
        voxel: coarse resolution: geodesic level-set spacing of the Reeb graph, m.
        fine_voxel: fine resolution: voxel of the clusters that refine the centre line, m.
        connect_radius: neighbourhood radius between fine cluster centres, m
            (default ``1.5 * fine_voxel``; strands closer than this merge).
        max_gap: longest gap in the points (occlusion) that is bridged, m.
        max_bridge_angle_deg: a bridge must leave each strand end within this angle of the
            strand's direction, degrees.
        max_start_dist: how far the first cluster may be from ``fixed_end``, m.
        min_cluster_frac: fine voxels with fewer points than this fraction of the median voxel
            count (and at least 2) are dropped as outliers.
        w_gap: cost of a bridged gap per metre of gap, in metres of covered cable.
        w_angle: weight of the turning-angle penalty (see the module docstring).
        smoothing: bandwidth of the centre-line regression along the arc, m
            (default ``fine_voxel``).
        beam: beam width of the path search.
        min_points: fewer valid points than this fail cleanly.
        min_length: a chain shorter than this fails, m.
        inlier_dist: distance to the chain under which a point counts as covered, m.
        include_fixed_end: put ``fixed_end`` itself first on the chain.
        expected_length: the cable's known length, m. A chain shorter than
            ``min_length_coverage`` of it is refused (``ok`` False, ``too_short`` True,
            confidence 0): a mask that shows a fraction of the cable gives a chain that
            explains its points well but is not the cable.
        min_length_coverage: smallest acceptable ``length / expected_length``.
        view: what the camera sees (3-D points only). A gap that it shows hidden behind
            something above the table (a robot arm holding the cable) is bridged up to
            ``max_hidden_gap``; a fixed end that it shows hidden gets a cluster of its own, so
            the chain can start there and bridge to the first visible strand.
        max_hidden_gap: longest hidden gap that is bridged, m.

    Returns:
        A :class:`ReebResult`; ``ok`` is False (with a message) on empty, tiny or unusable input.

    Raises:
        PerceptionError: on wrongly shaped arguments.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise PerceptionError(f"points must be an (M, 2|3) array, got shape {pts.shape}")
    dim = pts.shape[1]
    start_pos = np.asarray(fixed_end, dtype=np.float64).reshape(-1)
    if start_pos.shape != (dim,) or not np.all(np.isfinite(start_pos)):
        raise PerceptionError(f"fixed_end must be a finite ({dim},) position, got {start_pos}")
    if not is_whole_number(n_nodes) or not 2 <= n_nodes <= MAX_NODES:
        raise PerceptionError(
            f"n_nodes must be a whole number in 2..{MAX_NODES}, got {n_nodes!r:.20}"
        )
    if not (voxel > 0 and fine_voxel > 0 and fine_voxel <= voxel):
        raise PerceptionError(f"need 0 < fine_voxel <= voxel, got {fine_voxel}, {voxel}")
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < min_points:
        return _fail(n_nodes, dim, f"too few points: {len(pts)} < {min_points}")
    radius = 1.5 * fine_voxel if connect_radius is None else connect_radius
    bandwidth = 1.0 * fine_voxel if smoothing is None else smoothing

    # 1. fine clusters, density filter
    _, centres, counts = voxel_labels(pts, fine_voxel)
    keep = counts >= max(2.0, min_cluster_frac * float(np.median(counts)))
    centres, counts = centres[keep], counts[keep].astype(np.float64)
    hidden_start = (
        view is not None
        and dim == 3
        and len(centres) > 0
        and not np.any(np.linalg.norm(centres - start_pos, axis=1) <= max_start_dist)
        and bool(view.hidden(start_pos[None, :])[0])
    )
    if hidden_start:  # the clamp is hidden (an arm above it): start from the known fixed end
        centres = np.vstack([centres, start_pos])
        counts = np.append(counts, float(np.median(counts)))
    n_fine = len(centres)
    if n_fine < 2:
        return _fail(n_nodes, dim, "no dense cluster of points (all look like outliers)")

    # 2. neighbourhood graph and gap bridges
    tree = cKDTree(centres)
    edges = tree.query_pairs(radius, output_type="ndarray").reshape(-1, 2)
    edges, bridge_cost = _bridge_components(
        centres,
        edges,
        max_gap,
        1.5 * fine_voxel,
        np.radians(max_bridge_angle_deg),
        view if dim == 3 else None,
        max_hidden_gap,
    )
    lengths = np.linalg.norm(centres[edges[:, 0]] - centres[edges[:, 1]], axis=1)
    if hidden_start:
        assert view is not None
        link = _hidden_link(centres, n_fine - 1, view, max_hidden_gap)
        if link is not None:
            edges = np.vstack([edges, [[n_fine - 1, link]]])
            link_length = float(np.linalg.norm(centres[n_fine - 1] - centres[link]))
            lengths = np.append(lengths, link_length)
            bridge_cost = np.append(bridge_cost, link_length)
    n_bridges = len(bridge_cost)
    graph = coo_matrix(
        (np.maximum(lengths, 1e-9), (edges[:, 0], edges[:, 1])), shape=(n_fine, n_fine)
    ).tocsr()
    _, comp = connected_components(graph, directed=False)

    # start: among clusters near the fixed end, the one in the heaviest component
    near = np.asarray(tree.query_ball_point(start_pos, max_start_dist), dtype=np.intp)
    diag = dict(n_clusters=n_fine, gaps_bridged=n_bridges)
    if near.size == 0:
        return _fail(
            n_nodes, dim, f"no cable points within {max_start_dist} m of the fixed end", **diag
        )
    comp_mass = np.bincount(comp, weights=counts)
    heaviest = near[comp_mass[comp[near]] == comp_mass[comp[near]].max()]
    start = int(heaviest[np.argmin(np.linalg.norm(centres[heaviest] - start_pos, axis=1))])

    # 3. Reeb graph of the geodesic distance from the fixed end
    geo = dijkstra(graph, directed=False, indices=start)
    reach = np.isfinite(geo)
    level = np.full(n_fine, -1, dtype=np.int64)
    level[reach] = np.floor(geo[reach] / voxel).astype(np.int64)
    # bridges never merge two sides of a gap into one coarse node: a gap is always an edge
    is_bridge = np.zeros(len(edges), dtype=bool)
    is_bridge[len(edges) - n_bridges :] = True
    same = (level[edges[:, 0]] == level[edges[:, 1]]) & reach[edges[:, 0]] & ~is_bridge
    sub = coo_matrix(
        (np.ones(int(same.sum())), (edges[same, 0], edges[same, 1])), shape=(n_fine, n_fine)
    )
    _, coarse = connected_components(sub, directed=False)
    coarse_ids, coarse = np.unique(np.where(reach, coarse, -1), return_inverse=True)
    if coarse_ids[0] == -1:  # unreachable clusters: label -1 -> drop
        coarse = coarse - 1
    n_coarse = int(coarse.max()) + 1
    diag["n_coarse"] = n_coarse
    mass = np.bincount(coarse[reach], weights=counts[reach], minlength=n_coarse)
    cen = np.zeros((n_coarse, dim))
    for d in range(dim):
        cen[:, d] = np.bincount(
            coarse[reach], weights=counts[reach] * centres[reach, d], minlength=n_coarse
        )
    cen /= np.maximum(mass, 1e-12)[:, None]
    ce = coarse[edges]
    cross = (ce[:, 0] != ce[:, 1]) & reach[edges[:, 0]] & reach[edges[:, 1]]
    cross |= is_bridge & reach[edges[:, 0]]
    adjacency: list[list[int]] = [[] for _ in range(n_coarse)]
    for a, b in sorted({(int(min(a, b)), int(max(a, b))) for a, b in ce[cross]}):
        adjacency[a].append(b)
        adjacency[b].append(a)
    gaps: dict[tuple[int, int], float] = {}
    first_bridge = len(edges) - n_bridges
    for k in np.flatnonzero(is_bridge & reach[edges[:, 0]]):
        a, b = sorted((int(ce[k, 0]), int(ce[k, 1])))
        gaps[(a, b)] = max(gaps.get((a, b), 0.0), float(bridge_cost[k - first_bridge]))

    # 4. path search on the coarse graph; gain = cable length each coarse node stands for
    per_metre = float(np.median(mass)) / voxel
    gain = mass / per_metre
    first = int(coarse[start])
    _add_crossing_jumps(cen, adjacency, gaps, first, max_gap, np.radians(max_bridge_angle_deg))
    prev = start_pos if np.linalg.norm(cen[first] - start_pos) > 0.25 * voxel else None
    path = _beam_path(
        first,
        cen,
        gain,
        adjacency,
        gaps,
        prev,
        spacing=voxel,
        w_gap=w_gap,
        w_angle=w_angle,
        beam=beam,
    )
    diag["n_path"] = len(path)

    # 5. refine with the fine clusters of the path's coarse nodes
    reached = np.where(reach, coarse, -1)
    if len(path) >= 2:
        path_pts = cen[np.asarray(path)]
        fine_pts, fine_w, t = _order_on_path(
            centres, counts, reached, path, path_pts, share_dist=radius
        )
    else:  # one coarse node: order along its principal axis, oriented away from the fixed end
        on_path = reached == path[0]
        fine_pts, fine_w = centres[on_path], counts[on_path]
        c = fine_pts - fine_pts.mean(axis=0)
        axis = np.linalg.svd(c * np.sqrt(fine_w)[:, None], full_matrices=False)[2][0]
        if (fine_pts.mean(axis=0) - start_pos) @ axis < 0:
            axis = -axis
        t = c @ axis
    t_lo = float(t.min())
    if include_fixed_end and len(path) >= 2:
        # nothing of the cable lies behind the clamp: start the line where the fixed end projects
        t_fe = float(_arc_positions(start_pos[None, :], np.zeros(1, np.intp), path_pts)[0][0])
        t_lo = min(max(t_lo, t_fe), float(t.max()))
    step = 0.5 * fine_voxel
    grid = np.arange(t_lo, t.max() + 0.5 * step, step)
    if len(grid) < 2:
        grid = np.array([t_lo, t.max()])
    line = _local_linear(t, fine_pts, fine_w, grid, bandwidth)
    if include_fixed_end:
        away = np.linalg.norm(line - start_pos, axis=1) > bandwidth
        first_away = int(np.argmax(away)) if away.any() else len(line)
        line = np.concatenate([start_pos[None, :], line[first_away:]], axis=0)
    if len(line) < 2:
        return _fail(n_nodes, dim, "cable points collapse to a single spot", **diag)
    length = float(polyline_lengths(line)[-1])
    if length < min_length:
        return _fail(n_nodes, dim, f"chain too short: {length:.3f} m < {min_length} m", **diag)
    nodes = resample_polyline(line, n_nodes)
    coverage = float(np.mean(chain_distances(pts, nodes) <= inlier_dist))
    message = f"chain of {length:.3f} m through {len(set(path))} of {n_coarse} Reeb nodes"
    if len(path) > len(set(path)):
        message += f", crossing itself {len(path) - len(set(path))} time(s)"
    if expected_length is None:
        return ReebResult(
            nodes, True, message, coverage=coverage, length=length, confidence=coverage, **diag
        )
    if not expected_length > 0:
        raise PerceptionError(f"expected_length must be positive, got {expected_length}")
    ratio = length / float(expected_length)
    too_short = ratio < min_length_coverage
    if too_short:
        message = (
            f"chain of {length:.3f} m covers {ratio:.0%} of the {expected_length:.3f} m cable "
            f"(< {min_length_coverage:.0%}): refused"
        )
    return ReebResult(
        nodes,
        not too_short,
        message,
        coverage=coverage,
        length=length,
        expected_length=float(expected_length),
        length_coverage=ratio,
        too_short=too_short,
        confidence=0.0 if too_short else float(coverage * min(ratio, 1.0)),
        **diag,
    )
