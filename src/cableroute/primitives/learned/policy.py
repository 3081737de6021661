"""The learned primitive policies (paper Sec. IV-C2) and their shipped weights.

:class:`HeatmapPolicy` and :class:`RegressionPolicy` implement the
:class:`~cableroute.core.interfaces.Policy` protocol: the input state is drawn as the
synthesized canvas (:func:`~cableroute.primitives.learned.canvas.render_canvas`), the network
predicts a pick and a place point (in the canvas frame, mapped back to the table), the pick is snapped to the nearest cable
node (``pick_node``, ``pick_yaw`` from :func:`~cableroute.primitives.base.pick_yaw_at`); for a
cross/insert while robot 0 holds, a pick at or before the held node is moved one node past it
(picking between the clamp and the holder cannot route the cable), and at least 13 cm past it.
Pick and place are kept clear of the posts as the rule's are
(:func:`~cableroute.primitives.base.clear_pick_node`,
:func:`~cableroute.primitives.base.keep_clear`; an insert's own channel excepted), and a stretch's
place is bounded by the taut path round the posts the held span touches, as the rule's
(:func:`~cableroute.primitives.reach.bound_stretch`, 90 % of the cable length).

The pick is moved into ``pick_span(inp, kind, leave_room=True)`` (``info["moved_into_span"]``
when it moved): a stretch leaves :data:`~cableroute.primitives.base.ROUTE_ROOM` (16 cm) of cable
before the loose end for the cross/insert grasp that follows, and a cross/insert grasps at least
:data:`~cableroute.primitives.base.ROUTE_GAP` (13 cm) beyond the holder (or at the loose end).

The heatmap's pick is the argmax over the pick map's pixels on the part of the cable the
primitive may grasp (:func:`pick_span` with ``leave_room``: a stretch between the clamp and the
target and 16 cm before the loose end, a cross/insert beyond the holder; dilated by one pixel; ``pick_on_cable=False``: the whole map, as
the paper): a grasp can only land on the cable, and a stretch beyond its fixture is no stretch.

Far-off prediction (the paper's failure mode C): ``far_off=True`` when the predicted pick (for the
heatmap: the whole map's argmax) lies more than ``max_pick_distance`` (3 cm) from the cable, or (heatmap) when the pick or the place
map is flat, i.e. its peak pixel probability is below ``min_peak``. ``info`` records the peak
probabilities, the entropies and the pick's distance to the cable.

The canvas is drawn in the frame the weights were trained in (their description's
``canvas.frame``): ``target`` (the step's fixture at the centre, the cable along ``+x``, the
side to bring it to at ``+y``; :func:`~cableroute.primitives.learned.canvas.target_frame`) or
``table`` (the paper's top-down image; weights without the key). Predictions are mapped back to
the table frame before they are snapped and checked.

Shipped weights: ``cableroute/weights/{heatmap,regression}.{pt,json}``, found with
``importlib.resources`` and checked against the SHA-256 in the JSON before loading; every loader
takes another folder instead (``--weights DIR``; :func:`cableroute.primitives.registry.make_policy`).
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from cableroute.core.errors import PrimitiveError
from cableroute.core.interfaces import PrimitiveAction, PrimitiveInput
from cableroute.core.state_dicts import state_dict_misfit
from cableroute.core.types import PRIMITIVE_KINDS, PrimitiveKind
from cableroute.primitives.base import (
    channel_posts,
    clear_pick_node,
    keep_clear,
    nearest_node,
    pick_span,
    pick_yaw_at,
    robot_for,
)
from cableroute.primitives.learned.canvas import (
    CanvasFrame,
    make_frame,
    render_canvas_arrays,
    size_problem,
)
from cableroute.primitives.reach import bound_stretch

LEARNED_NAMES = ("heatmap", "regression")
WEIGHTS_FORMAT_VERSION = 1


class _LearnedPolicy:
    name = "learned"

    def __init__(self, net: Any, description: dict[str, Any]):
        import torch

        self._torch = torch
        self.net = net.eval()
        self.description = description
        canvas = description.get("canvas", {})
        self.size = int(canvas.get("size", 64))
        self.extent = float(canvas.get("extent", 1.0))
        self.frame_kind = str(canvas.get("frame", "table"))
        far = description.get("far_off", {})
        self.min_peak = float(far.get("min_peak", 0.01))
        self.max_pick_distance = float(far.get("max_pick_distance", 0.03))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(size={self.size}, extent={self.extent})"

    def frame(self, inp: PrimitiveInput) -> CanvasFrame:
        """The canvas frame of an input: the table, or the step's target frame
        (:func:`~cableroute.primitives.learned.canvas.target_frame`), as the weights were
        trained (``canvas.frame`` of their description; ``table`` when absent)."""
        return make_frame(self.frame_kind, inp.nodes, inp.target_xy, int(inp.step.target_sign))

    def canvas(
        self, inp: PrimitiveInput, kind: PrimitiveKind, frame: CanvasFrame | None = None
    ) -> np.ndarray:
        """(C, H, W) canvas of a policy input, drawn in ``frame`` (default :meth:`frame`)."""
        f = self.frame(inp) if frame is None else frame
        nodes = np.array(inp.nodes, dtype=float)
        nodes[:, :2] = f.to_local(nodes)
        holder = None if inp.holder_xy is None else f.to_local(np.asarray(inp.holder_xy, float))
        return render_canvas_arrays(
            nodes,
            f.to_local(inp.fixtures),
            int(inp.step.fixture_index),
            f.sign(int(inp.step.target_sign)),
            kind,
            holder,
            size=self.size,
            extent=self.extent,
        )

    def _forward(self, canvas: np.ndarray):
        x = self._torch.from_numpy(canvas[None])
        # A net this small runs fastest on one thread (and does not fight parallel trials for
        # cores); torch's setting is global, so it is restored afterwards.
        threads = self._torch.get_num_threads()
        self._torch.set_num_threads(1)
        try:
            with self._torch.no_grad():
                return self.net(x)[0]
        finally:
            self._torch.set_num_threads(threads)

    def _decode(
        self, out: Any, inp: PrimitiveInput, kind: PrimitiveKind, frame: CanvasFrame
    ) -> tuple[np.ndarray, np.ndarray, dict[str, Any], bool]:
        """Pick and place (table frame), info and the flat-map flag from the network output."""
        raise NotImplementedError

    def act(self, inp: PrimitiveInput, kind: PrimitiveKind) -> PrimitiveAction:
        """Pick and place for ``kind`` serving ``inp.step`` (module doc)."""
        if kind not in PRIMITIVE_KINDS:
            raise PrimitiveError(f"unknown primitive kind {kind!r}; use one of {PRIMITIVE_KINDS}")
        frame = self.frame(inp)
        out = self._forward(self.canvas(inp, kind, frame))
        pick, place, info, flat = self._decode(out, inp, kind, frame)
        raw = info.get("raw_pick")
        return self.action_from_points(
            inp, kind, pick, place, info, flat, far_check=None if raw is None else np.array(raw)
        )

    def action_from_points(
        self,
        inp: PrimitiveInput,
        kind: PrimitiveKind,
        pick: np.ndarray,
        place: np.ndarray,
        info: dict[str, Any],
        flat: bool = False,
        far_check: np.ndarray | None = None,
    ) -> PrimitiveAction:
        """Snap a predicted pick to the cable and build the action (far-off check included).

        ``far_check``: the point whose distance to the cable decides a far-off prediction
        (default ``pick``; the heatmap passes its unrestricted argmax).
        """
        from cableroute.core.spatial import project_onto_cable

        nodes = inp.nodes
        probe = np.asarray(pick if far_check is None else far_check, float)
        dist = float(project_onto_cable(nodes, probe[None]).distance[0])
        j = nearest_node(nodes, pick)
        lo, hi = pick_span(inp, kind, leave_room=True)
        if not lo <= j <= hi:
            info["moved_into_span"] = j  # too near the holder or the loose end (module doc)
            j = int(np.clip(j, lo, hi))
        clear = clear_pick_node(inp, j, lo, hi)
        if clear != j:
            info["pick_moved_off_post"] = j
            j = clear
        if kind == "stretch":
            check = bound_stretch(inp, j, np.asarray(place, float))
            if check.clamped:
                info["wrap_clamped"] = True
                place = check.place
        ignore = channel_posts(inp) if kind == "insert" else ()
        place, kept_clear = keep_clear(place, inp.fixtures, ignore=ignore)
        if kept_clear:
            info["kept_clear"] = True
        far = bool(flat or dist > self.max_pick_distance)
        info.update(
            predicted_pick=[float(pick[0]), float(pick[1])],
            pick_distance=dist,
            far_off_reason=("flat heatmap" if flat else "")
            + (" pick far from cable" if dist > self.max_pick_distance else ""),
        )
        return PrimitiveAction(
            kind=kind,
            robot=robot_for(kind),
            pick_xy=(float(nodes[j, 0]), float(nodes[j, 1])),
            pick_yaw=pick_yaw_at(nodes, j),
            place_xy=(float(place[0]), float(place[1])),
            pick_node=j,
            hold_after=kind == "stretch",
            far_off=far,
            info=info,
        )


class HeatmapPolicy(_LearnedPolicy):
    """Pick and place from the argmax of the heatmap network's two pixel softmaxes.

    Args:
        net: a :class:`~cableroute.primitives.learned.models.HeatmapNet`.
        description: the weights' JSON description (canvas, far-off thresholds).
    """

    name = "heatmap"

    def __init__(self, net: Any, description: dict[str, Any], pick_on_cable: bool = True):
        super().__init__(net, description)
        self.pick_on_cable = bool(pick_on_cable)

    def _decode(self, out, inp, kind, frame):
        from cableroute.primitives.learned.decode import decode_heatmaps

        mask = None
        if self.pick_on_cable:
            lo, hi = pick_span(inp, kind, leave_room=True)
            mask = span_mask(frame.to_local(inp.nodes), lo, hi, self.size, self.extent)
        d = decode_heatmaps(out, self.size, self.extent, pick_mask=mask)
        flat = bool(np.min(d.peak) < self.min_peak)
        info = {
            "pick_peak": float(d.peak[0]),
            "place_peak": float(d.peak[1]),
            "pick_entropy": float(d.entropy[0]),
            "place_entropy": float(d.entropy[1]),
        }
        if d.raw_pick is not None:
            raw = frame.to_table(d.raw_pick)
            info["raw_pick"] = [float(raw[0]), float(raw[1])]
        return frame.to_table(d.pick), frame.to_table(d.place), info, flat


class RegressionPolicy(_LearnedPolicy):
    """Pick and place regressed by the regression network.

    Args:
        net: a :class:`~cableroute.primitives.learned.models.RegressionNet`.
        description: the weights' JSON description.
    """

    name = "regression"

    def _decode(self, out, inp, kind, frame):
        from cableroute.primitives.learned.decode import decode_regression

        pick, place = decode_regression(out, self.extent)
        return frame.to_table(pick), frame.to_table(place), {}, False


def span_mask(nodes: np.ndarray, lo: int, hi: int, size: int, extent: float) -> np.ndarray | None:
    """(size, size) pixels of the cable between nodes ``lo`` and ``hi``, dilated by one pixel;
    None when that part of the cable is off the canvas."""
    from scipy.ndimage import binary_dilation

    from cableroute.core.geometry import polyline_lengths, resample_polyline
    from cableroute.primitives.learned.canvas import pixel_size, table_to_pixel

    part = np.asarray(nodes, dtype=float)[lo : hi + 1, :2]
    if part.shape[0] == 1:
        part = np.vstack([part, part])
    length = float(polyline_lengths(part)[-1])
    n = max(int(np.ceil(length / (0.4 * pixel_size(size, extent)))) + 1, 2)
    rc = np.rint(table_to_pixel(resample_polyline(part, n), size, extent)).astype(int)
    ok = np.all((rc >= 0) & (rc < size), axis=1)
    if not np.any(ok):
        return None
    mask = np.zeros((size, size), dtype=bool)
    mask[rc[ok, 0], rc[ok, 1]] = True
    return binary_dilation(mask, iterations=1)


def weights_folder() -> Path:
    """The shipped weights' folder."""
    return Path(str(resources.files("cableroute") / "weights"))


def _number(where: str, value: Any, low: float, high: float) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and low <= value <= high):
        raise PrimitiveError(f"{where}: expected a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def check_description(desc: Any, js: Path, name: str) -> dict[str, Any]:
    """Check a weights description's fields before anything is built from them.

    Raises:
        PrimitiveError: one line naming the file and the field at fault.
    """
    if not isinstance(desc, dict):
        raise PrimitiveError(f"{js}: expected a JSON object, got {type(desc).__name__}")
    if desc.get("format_version") != WEIGHTS_FORMAT_VERSION or desc.get("architecture") != name:
        raise PrimitiveError(f"{js}: not format_version {WEIGHTS_FORMAT_VERSION} {name} weights")
    from cableroute.primitives.learned.canvas import CHANNELS, FRAMES

    if desc.get("in_channels") != len(CHANNELS) or isinstance(desc.get("in_channels"), bool):
        raise PrimitiveError(
            f"{js}: in_channels is {desc.get('in_channels')!r}; the canvas has {len(CHANNELS)} "
            "channels"
        )
    canvas = desc.get("canvas", {})
    if not isinstance(canvas, dict):
        raise PrimitiveError(f"{js}: canvas: expected an object, got {canvas!r}")
    problem = size_problem(canvas.get("size", 64))
    if problem:
        raise PrimitiveError(f"{js}: canvas.size: {problem}")
    _number(f"{js}: canvas.extent", canvas.get("extent", 1.0), 0.1, 10.0)
    if canvas.get("frame", "table") not in FRAMES:
        raise PrimitiveError(
            f"{js}: canvas.frame: expected one of {', '.join(FRAMES)}, got {canvas.get('frame')!r}"
        )
    if "channels" in canvas and canvas["channels"] != list(CHANNELS):
        raise PrimitiveError(f"{js}: canvas.channels differ from this cableroute's canvas")
    far = desc.get("far_off", {})
    if not isinstance(far, dict):
        raise PrimitiveError(f"{js}: far_off: expected an object, got {far!r}")
    _number(f"{js}: far_off.min_peak", far.get("min_peak", 0.01), 0.0, 1.0)
    _number(f"{js}: far_off.max_pick_distance", far.get("max_pick_distance", 0.03), 0.0, 1.0)
    kwargs = desc.get("model_kwargs", {})
    if not isinstance(kwargs, dict) or not all(
        isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1024 for v in kwargs.values()
    ):
        raise PrimitiveError(
            f"{js}: model_kwargs: expected whole numbers in [1, 1024], got {kwargs!r}"
        )
    file = desc.get("weights_file", f"{name}.pt")
    if not isinstance(file, str) or Path(file).name != file or file in ("", ".", ".."):
        raise PrimitiveError(
            f"{js}: weights_file must be a file name in the same folder, got {file!r}"
        )
    if not isinstance(desc.get("sha256"), str):
        raise PrimitiveError(f"{js}: records no sha256 of the weights")
    return desc


def load_description(name: str, folder: str | Path | None = None) -> dict[str, Any]:
    """The JSON description of the weights called ``name`` (in ``folder``, default
    :func:`weights_folder`), its fields checked (:func:`check_description`).

    Raises:
        PrimitiveError: unknown name, no description, or a malformed one.
    """
    if name not in LEARNED_NAMES:
        raise PrimitiveError(f"unknown learned policy {name!r}; use one of {LEARNED_NAMES}")
    base = Path(folder) if folder is not None else weights_folder()
    js = base / f"{name}.json"
    if not js.is_file():
        raise PrimitiveError(
            f"no {name} weights in {base} ({name}.json missing); train them with "
            f"`cableroute train primitives --model {name}` or use --policy rule"
        )
    try:
        desc = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise PrimitiveError(f"cannot read {js}: {_one_line(exc)}") from None
    return check_description(desc, js, name)


def _one_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = lines[0] if lines else type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def build_checked_net(name: str, desc: dict[str, Any], blob: bytes, source: Path) -> Any:
    """The network of checked description ``desc`` with the state dict in ``blob``, after a
    load, shape and sanity check: every tensor finite, one forward pass on a blank canvas of
    the description's size giving finite values of the expected shape.

    Raises:
        PrimitiveError: one line naming ``source`` and what is wrong.
    """
    import io
    import pickle

    import torch

    from cableroute.primitives.learned.models import build_model

    try:
        net = build_model(name, int(desc["in_channels"]), **desc.get("model_kwargs", {}))
    except (TypeError, ValueError) as exc:
        raise PrimitiveError(
            f"{source}: cannot build the {name} network: {_one_line(exc)}"
        ) from None
    try:
        state = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as exc:
        first = _one_line(exc).split(". ")[0][:100]
        raise PrimitiveError(
            f"{source}: not a PyTorch state dict, truncated or of another format "
            f"({type(exc).__name__}: {first})"
        ) from None
    misfit = state_dict_misfit(net.state_dict(), state, f"the {name} network its JSON describes")
    if misfit:
        raise PrimitiveError(f"{source}: {misfit}")
    net.load_state_dict(state)
    size = int(desc.get("canvas", {}).get("size", 64))
    want = (1, 2, size, size) if name == "heatmap" else (1, 4)
    net.eval()
    try:
        with torch.no_grad():
            out = net(torch.zeros(1, int(desc["in_channels"]), size, size))
    except RuntimeError as exc:
        raise PrimitiveError(f"{source}: a forward pass fails: {_one_line(exc)}") from None
    if tuple(out.shape) != want or not bool(torch.isfinite(out).all()):
        raise PrimitiveError(
            f"{source}: a forward pass gives {tuple(out.shape)} "
            f"{'finite' if bool(torch.isfinite(out).all()) else 'non-finite'} values, "
            f"expected finite {want}"
        )
    return net


def load_learned_policy(
    name: str, folder: str | Path | None = None
) -> HeatmapPolicy | RegressionPolicy:
    """Build the ``heatmap`` or ``regression`` policy from its weights.

    The description is checked field by field, the weights file by its SHA-256, then by
    :func:`build_checked_net` (they load into the network described, hold finite values and
    give a finite forward pass), so unusable weights fail here with one line, not mid-episode.

    Args:
        name: ``"heatmap"`` or ``"regression"``.
        folder: a folder holding ``<name>.pt`` and ``<name>.json`` (default:
            :func:`weights_folder`).

    Raises:
        PrimitiveError: unknown name, weights missing, their hash does not match, or they are
            unusable.
    """
    desc = load_description(name, folder)
    base = Path(folder) if folder is not None else weights_folder()
    pt = base / desc.get("weights_file", f"{name}.pt")
    if not pt.is_file():
        raise PrimitiveError(f"{name} weights file {pt} is missing; retrain or use --policy rule")
    try:
        blob = pt.read_bytes()
    except OSError as exc:
        raise PrimitiveError(f"cannot read {pt}: {exc.strerror}") from None
    digest = hashlib.sha256(blob).hexdigest()
    if digest != desc.get("sha256"):
        raise PrimitiveError(
            f"{pt}: SHA-256 {digest[:12]}... does not match its JSON ({str(desc.get('sha256'))[:12]}...)"
        )
    net = build_checked_net(name, desc, blob, pt)
    cls = HeatmapPolicy if name == "heatmap" else RegressionPolicy
    return cls(net, desc)
