"""Image morphing (course section 1): cross-dissolve, feature and mesh warps, whole sequences.

A morph frame warps the source image S and the target image T toward the same in-between shape
(lines or mesh interpolated with the warp weight) and cross-dissolves them with the dissolve
weight: I = S_warped·(1 - d) + T_warped·d. Warp and dissolve follow their own kinegraphs.
The spec is the JSON of the command line and the Blender rigs (see `parse_spec`).

Colour: the images are premultiplied (colour times alpha). With blend_space "FILE" the frame
functions warp and mix the values as given (linear float images, or encoded values on purpose);
with "LINEAR" they take sRGB-encoded images (the values of 8/16-bit files), decode them to linear
light, warp and mix there as Blender's compositor does, and encode the result again (through the
lookup tables of morph.light, the encode fused into the warp's blocks: a linear-light frame costs
about as much as one in file values).

Memory: the warps and the dissolve work in blocks of rows, so their temporaries stay at a few
MiB whatever the line count. A feature frame warps and dissolves each block in one go, so it
needs the two input images and the output (measured peak of `morph_frame` beyond its inputs at
1080p RGBA with 20 lines: 1 frame + 41.3 MB with two threads and the adaptive field, 16.1 MB
with the exact one); a mesh frame also holds one pass-1 image (the mix runs in pass 2's blocks).
The pass-1 image and the adaptive field's node rows are kept from frame to frame (sample.FRAME_ARRAYS, 33.5 +
8.4 MB at 1080p RGBA, replaced when the image size changes), and `out=` takes the frame's result, so a loop over
frames that passes one array (the bakes do) allocates nothing of 8 MiB or more per frame: under Blender 4.3's
jemalloc every such array was page-faulted in anew.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator, Optional, Union

import numpy as np

from ..kinegraph import graphs as kinegraph
from . import light
from .adaptive import DEFAULT_TOLERANCE, check_tolerance
from .lines import FieldParams, check_line_pair, feature_source_coords_many, feature_warp_many, subsample_offsets
from .mesh import check_mesh_pair, mesh_dissolve, mesh_source_coords, mesh_warp
from .sample import Scratch, check_border, check_out, for_blocks, resize, to_float_image, worker_pool

METHODS = ("FEATURE", "MESH", "DISSOLVE")
BLEND_SPACES = ("FILE", "LINEAR")
KINEGRAPH_KEYS = ("kind", "shape", "m", "n", "jump_at", "samples")


@dataclass(frozen=True)
class Kinegraph:
    """A kinegraph spec (see core.kinegraph.alpha) mapping normalized time to a weight."""

    kind: str = "LINEAR"
    options: dict = field(default_factory=dict)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Weight in [0, 1] at normalized times t."""
        return kinegraph.alpha(self.kind, t, **self.options)

    @staticmethod
    def from_json(data: Optional[Union[str, dict]]) -> "Kinegraph":
        """Build from "LINEAR" or {"kind": ..., "shape": ..., "m": ..., "samples": [[T, a], ...]}."""
        if data is None:
            return Kinegraph()
        if isinstance(data, str):
            data = {"kind": data}
        if not isinstance(data, dict) or "kind" not in data:
            raise ValueError(f"a kinegraph is a kind name or an object with a 'kind', got {data!r}")
        unknown = set(data) - set(KINEGRAPH_KEYS)
        if unknown:
            raise ValueError(f"unknown kinegraph keys {sorted(unknown)}; allowed {KINEGRAPH_KEYS}")
        opts = {k: v for k, v in data.items() if k != "kind"}
        if "shape" in opts:
            opts["shape"] = str(opts["shape"]).upper()
        if "samples" in opts:
            pts = np.asarray(opts["samples"], np.float64)
            if pts.ndim != 2 or pts.shape[1] != 2:
                raise ValueError("kinegraph samples must be a list of [T, alpha] pairs")
            opts["samples"] = (pts[:, 0], pts[:, 1])
        kg = Kinegraph(str(data["kind"]).upper(), opts)
        kg(np.array([0.0, 1.0]))
        return kg

    def to_json(self) -> dict:
        """The JSON form that from_json reads back."""
        out = {"kind": self.kind}
        for key, value in self.options.items():
            out[key] = np.column_stack(value).tolist() if key == "samples" else value
        return out


@dataclass(frozen=True)
class MorphSpec:
    """Everything but the images: method, correspondences, field parameters, timing, borders."""

    method: str
    source: Optional[np.ndarray] = None
    target: Optional[np.ndarray] = None
    params: FieldParams = FieldParams()
    warp: Kinegraph = Kinegraph()
    dissolve: Kinegraph = Kinegraph()
    border: str = "CLAMP"
    supersample: int = 1
    tolerance: float = DEFAULT_TOLERANCE

    def check(self, width: int, height: int) -> None:
        """Raise ValueError if the correspondences do not suit a width x height image."""
        if self.method == "FEATURE":
            check_line_pair(self.source, self.target)
        elif self.method == "MESH":
            check_mesh_pair(self.source, self.target, width, height)

    def shape_at(self, w: float) -> Optional[np.ndarray]:
        """The in-between lines or mesh at warp weight w (endpoints interpolated linearly)."""
        if self.method == "DISSOLVE":
            return None
        return (1.0 - w) * np.asarray(self.source, np.float64) + w * np.asarray(self.target, np.float64)


def parse_spec(data: dict) -> MorphSpec:
    """Read the morph JSON (pixel coordinates, origin top-left, y down) into a MorphSpec.

    {"method": "feature", "a": 1, "b": 2, "p": 0.5, "source_lines": [[x0, y0, x1, y1], ...],
    "target_lines": [...]}, {"method": "mesh", "source_mesh": [[[x, y], ...], ...],
    "target_mesh": [...]} or {"method": "dissolve"}; optional "warp" and "dissolve" kinegraphs,
    "border" (clamp or transparent), "supersample" (1..8) and "tolerance" (pixels of position
    error the feature field may have, default 1/512; 0 computes it exactly at every pixel).
    """
    if not isinstance(data, dict):
        raise ValueError("the morph spec must be a JSON object")
    method = str(data.get("method", "")).upper()
    if method not in METHODS:
        raise ValueError(f"method must be one of feature, mesh, dissolve, got {data.get('method')!r}")
    common = dict(warp=Kinegraph.from_json(data.get("warp")),
                  dissolve=Kinegraph.from_json(data.get("dissolve")),
                  border=check_border(data.get("border", "CLAMP")),
                  supersample=_number(data, "supersample", 1, int),
                  tolerance=check_tolerance(_number(data, "tolerance", DEFAULT_TOLERANCE)))
    subsample_offsets(common["supersample"])
    if method == "FEATURE":
        for key in ("source_lines", "target_lines"):
            if key not in data:
                raise ValueError(f"a feature morph needs '{key}'")
        src, dst = check_line_pair(data["source_lines"], data["target_lines"])
        params = FieldParams(_number(data, "a", 1.0), _number(data, "b", 2.0), _number(data, "p", 0.5))
        return MorphSpec(method, src, dst, params, **common)
    if method == "MESH":
        for key in ("source_mesh", "target_mesh"):
            if key not in data:
                raise ValueError(f"a mesh morph needs '{key}'")
        src = np.asarray(data["source_mesh"], np.float64)
        dst = np.asarray(data["target_mesh"], np.float64)
        if src.shape != dst.shape:
            raise ValueError(f"meshes differ in size: source {src.shape[:2]}, target {dst.shape[:2]}")
        return MorphSpec(method, src, dst, **common)
    return MorphSpec(method, **common)


def _number(data: dict, key: str, default: float, kind: type = float):
    """data[key] as a number, or ValueError naming the key."""
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key!r} must be a number, got {value!r}")
    if kind is int and value != int(value):
        raise ValueError(f"{key!r} must be a whole number, got {value!r}")
    return kind(value)


def spec_to_json(spec: MorphSpec) -> dict:
    """The JSON form of a spec (what parse_spec reads back)."""
    out = {"method": spec.method.lower(), "warp": spec.warp.to_json(),
           "dissolve": spec.dissolve.to_json(), "border": spec.border.lower(),
           "supersample": spec.supersample, "tolerance": spec.tolerance}
    if spec.method == "FEATURE":
        out.update(a=spec.params.a, b=spec.params.b, p=spec.params.p,
                   source_lines=np.asarray(spec.source).tolist(),
                   target_lines=np.asarray(spec.target).tolist())
    elif spec.method == "MESH":
        out.update(source_mesh=np.asarray(spec.source).tolist(),
                   target_mesh=np.asarray(spec.target).tolist())
    return out


def cross_dissolve(source: np.ndarray, target: np.ndarray, tau: float,
                   finish: Optional[Callable[[np.ndarray], None]] = None,
                   scratch: Optional[Scratch] = None, out: Optional[np.ndarray] = None) -> np.ndarray:
    """I = S·(1 - τ) + T·τ (course section 1), in float32; `finish` runs on each block of rows in
    place (see lines.feature_warp_many), `scratch` lends the work array, `out` (C-contiguous float32 of the
    images' shape) receives the result instead of a new array.

    Blocks of at most light.BLOCK_VALUES values, mixed into the output with one reused temporary, so that
    the block is still in the core's cache when `finish` encodes it (32-row blocks of 1080p, 983 KB, and
    two fresh temporaries of that size each, were not)."""
    if source.shape != target.shape:
        raise ValueError(f"cross-dissolve needs equal image shapes, got {source.shape} and {target.shape}")
    source, target = (np.asarray(img, np.float32) for img in (source, target))
    tau32 = np.float32(tau)
    keep = np.float32(1.0) - tau32
    out = check_out(out, source.shape, source, target)
    rows = max(1, light.BLOCK_VALUES // max(1, int(np.prod(source.shape[1:]))))
    scratch = scratch or Scratch()

    def block(r: int) -> None:
        """Mix (and finish) rows r .. r + rows."""
        with scratch.lease():
            mixed = out[r:r + rows]
            np.multiply(source[r:r + rows], keep, out=mixed)
            other = scratch.get("other", mixed.shape)
            np.multiply(target[r:r + rows], tau32, out=other)
            mixed += other
            if finish is not None:
                finish(mixed)

    with worker_pool() as pool:
        for_blocks(block, range(0, source.shape[0], rows), pool)
    return out


def frame_times(frame: np.ndarray, frames: int) -> np.ndarray:
    """Normalized time of frame numbers 1..frames: frame 1 is 0 (source), frame N is 1 (target)."""
    if int(frames) < 2:
        raise ValueError(f"a morph sequence needs at least 2 frames, got {frames}")
    return (np.asarray(frame, np.float64) - 1.0) / (int(frames) - 1.0)


def match_images(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Both images as float32 with equal size and channels; the target resampled if needed."""
    s = to_float_image(source)
    t = to_float_image(target)
    message = ""
    if s.shape[:2] != t.shape[:2]:
        message = (f"target {t.shape[1]}x{t.shape[0]} resampled to the source's "
                   f"{s.shape[1]}x{s.shape[0]}")
        t = resize(t, s.shape[0], s.shape[1])
    c = max(s.shape[2], t.shape[2])
    return _channels(s, c), _channels(t, c), message


def _channels(img: np.ndarray, c: int) -> np.ndarray:
    """Expand gray to RGB and add an opaque alpha so both images have c channels."""
    if img.shape[2] == c:
        return img
    if img.shape[2] in (1, 2) and c >= 3:
        gray = np.repeat(img[:, :, :1], 3, axis=2)
        alpha = img[:, :, 1:2] if img.shape[2] == 2 else np.ones_like(img[:, :, :1])
        img = np.concatenate([gray, alpha], axis=2) if c == 4 else gray
    if img.shape[2] < c:
        img = np.concatenate([img, np.ones(img.shape[:2] + (c - img.shape[2],), np.float32)], axis=2)
    return img


def warp_pair(source: np.ndarray, target: np.ndarray, spec: MorphSpec,
              w: float, scratch: Optional[Scratch] = None,
              out: Optional[tuple] = None) -> tuple[np.ndarray, np.ndarray]:
    """S and T both warped to the in-between shape at warp weight w (`scratch` lends the work arrays); `out`, two
    C-contiguous float32 arrays of the images' shapes, receives them instead of new arrays (Baked Warps' loop
    passes the same pair every frame: no array of 8 MiB or more allocated per frame). DISSOLVE warps nothing and
    returns the images themselves, `out` untouched."""
    if out is not None and (len(out) != 2 or np.may_share_memory(out[0], out[1])):
        raise ValueError(f"out must be a pair of two separate arrays, got {len(out)} arrays")
    if spec.method == "DISSOLVE":
        return source, target
    mid = spec.shape_at(w)
    if spec.method == "FEATURE":
        ws, wt = feature_warp_many([source, target], mid, [spec.source, spec.target],
                                   spec.params, spec.border, spec.supersample,
                                   tolerance=spec.tolerance, scratch=scratch, out=out)
        return ws, wt
    first, second = (None, None) if out is None else out
    for o in (first, second):
        if o is not None:
            check_out(o, source.shape, source, target)
    return (mesh_warp(source, spec.source, mid, spec.border, scratch, first),
            mesh_warp(target, spec.target, mid, spec.border, scratch, second))


def check_blend_space(space: str) -> str:
    """The blend space in upper case, or ValueError naming the allowed ones."""
    mode = str(space).upper()
    if mode not in BLEND_SPACES:
        raise ValueError(f"blend space must be one of {tuple(s.lower() for s in BLEND_SPACES)}, not {space!r}")
    return mode


def morph_frame(source: np.ndarray, target: np.ndarray, spec: MorphSpec, w: float,
                d: float, blend_space: str = "FILE", out: Optional[np.ndarray] = None) -> np.ndarray:
    """One in-between image: warp weight w, dissolve weight d (both in [0, 1]).

    Premultiplied images in, premultiplied out. blend_space "LINEAR": the images hold sRGB-encoded
    colour, which is decoded to linear light for the warp and the mix and encoded again after
    (what the compositor renders from 8-bit files); "FILE": the values are mixed as they are.
    `out` (C-contiguous float32 of the images' shape, not one of them) receives the frame instead of
    a new array, the same values bit for bit: a loop over frames that passes one kept array
    allocates nothing of 8 MiB or more per frame (those page-fault anew in Blender 4.3's jemalloc).
    """
    _check_weights(w, d)
    h, wd = source.shape[:2]
    spec.check(wd, h)
    if check_blend_space(blend_space) == "LINEAR":
        s, t = (light.convert(img, decode=True) for img in (source, target))
        return _mixed(s, t, spec, w, d, _encoder(spec, s, t), out=out)
    return _mixed(source, target, spec, w, d, out=out)


def unit_blocks(spec: MorphSpec, source: np.ndarray, target: np.ndarray) -> bool:
    """True if every block of the morph's frames holds values in [0, 1] with alpha exactly 1, so that the
    linear-light encode needs no range or alpha check (light.block_encoder's unit).

    So it is for opaque images in [0, 1] under the dissolve and the feature warp with clamped borders and one
    sample: a bilinear lerp a + (b - a)·w with w in [0, 1] stays within [a, b] in float32, and the mix
    weights keep = 1 - τ and τ sum to exactly 1 in float32; not under the mesh warp (its area weights sum to 1
    only within rounding), supersampling (the same) or transparent borders."""
    exact = spec.method == "DISSOLVE" or (spec.method == "FEATURE" and spec.supersample == 1
                                          and spec.border == "CLAMP")
    return exact and light.unit_opaque(source) and light.unit_opaque(target)


def near_unit_blocks(spec: MorphSpec, source: np.ndarray, target: np.ndarray) -> bool:
    """True if the morph's frames come from opaque images in [0, 1] through weights that sum to 1 only within
    float32 rounding (the mesh warp and supersampled feature warps, clamped borders): their values lie in [0, 1]
    and alpha at 1 up to that rounding (tests/core/test_morph_light.py: 3 steps of 2**-24 through the mesh
    taps, up to 2 max(H, W) steps where a pass compresses more than 7 pixels into one and sums areas in
    float32), which light.block_encoder's near_unit clamps and sets to 1 instead of checking and dividing by
    alpha."""
    resampled = spec.method == "MESH" or (spec.method == "FEATURE" and spec.supersample > 1)
    return (resampled and spec.border == "CLAMP" and light.unit_opaque(source)
            and light.unit_opaque(target))


def _encoder(spec: MorphSpec, source: np.ndarray, target: np.ndarray) -> Callable[[np.ndarray], None]:
    """The block encoder of a linear-light morph of these decoded images (unit, near-unit or checked)."""
    unit = unit_blocks(spec, source, target)
    return light.block_encoder(unit=unit, near_unit=not unit and near_unit_blocks(spec, source, target))


def _check_weights(w: float, d: float) -> None:
    """ValueError unless the warp and dissolve weights lie in [0, 1]."""
    for name, value in (("warp", w), ("dissolve", d)):
        if not (np.isfinite(value) and 0.0 <= value <= 1.0):
            raise ValueError(f"{name} weight must lie in [0, 1], got {value}")


def _mixed(source: np.ndarray, target: np.ndarray, spec: MorphSpec, w: float, d: float,
           finish: Optional[Callable[[np.ndarray], None]] = None,
           scratch: Optional[Scratch] = None, out: Optional[np.ndarray] = None) -> np.ndarray:
    """morph_frame's warp and mix of checked weights, `finish` run on each block of the result, `scratch`
    lending the work arrays (one for every frame of a sequence), the result written into `out` if given."""
    if spec.method == "FEATURE":
        if source.shape != target.shape:
            raise ValueError(f"cross-dissolve needs equal image shapes, got {source.shape} and "
                             f"{target.shape}")
        # the dissolve fused into the warp's blocks: same arithmetic as cross_dissolve
        return feature_warp_many([source, target], spec.shape_at(w), [spec.source, spec.target],
                                 spec.params, spec.border, spec.supersample, dissolve=d,
                                 tolerance=spec.tolerance, finish=finish, scratch=scratch,
                                 out=None if out is None else [out])[0]
    if spec.method == "MESH":          # the dissolve fused into pass 2's blocks, as cross_dissolve computes it
        return mesh_dissolve(source, target, spec.source, spec.target, spec.shape_at(w), d, spec.border, finish,
                             scratch, out)
    return cross_dissolve(source, target, d, finish, scratch, out)


def sequence_weights(spec: MorphSpec, frames: int, first: int = 1,
                     last: Optional[int] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame numbers first..last of an N-frame morph with their warp and dissolve weights."""
    last = frames if last is None else last
    if not 1 <= first <= last <= frames:
        raise ValueError(f"frame range {first}..{last} must lie within 1..{frames}")
    numbers = np.arange(first, last + 1)
    t = frame_times(numbers, frames)
    return numbers, spec.warp(t), spec.dissolve(t)


def morph_sequence(source: np.ndarray, target: np.ndarray, spec: MorphSpec, frames: int,
                   first: int = 1, last: Optional[int] = None,
                   blend_space: str = "FILE", out: Optional[np.ndarray] = None) -> Iterator[tuple[int, np.ndarray]]:
    """Yield (frame number, image) for frames first..last of an N-frame morph S → T.

    blend_space as for morph_frame; with "LINEAR" the images are decoded once, each frame encoded. With `out`
    (as for morph_frame) every frame is written into it and it is the image yielded, valid until the next
    frame: for a loop that writes each frame away (Baked Frames), so that no frame allocates its result.
    """
    numbers, ws, ds = sequence_weights(spec, frames, first, last)
    h, wd = source.shape[:2]
    spec.check(wd, h)
    finish = None
    if check_blend_space(blend_space) == "LINEAR":
        source, target = (light.convert(img, decode=True) for img in (source, target))
        finish = _encoder(spec, source, target)
    if out is not None:
        check_out(out, source.shape, source, target)
    scratch = Scratch()                     # the warps' work arrays, kept from frame to frame
    for n, w, d in zip(numbers, ws, ds):
        _check_weights(float(w), float(d))
        yield int(n), _mixed(source, target, spec, float(w), float(d), finish, scratch, out)


def source_coords(spec: MorphSpec, width: int, height: int, w: float) -> tuple:
    """Per pixel the positions read from S and from T at warp weight w: ((sx, sy), (tx, ty)).

    Positions are in pixel coordinates (origin top-left, y down), (H, W) float32 each. This is the
    map the compositor's Map UV nodes read; for MESH it composes the two passes into one lookup.
    """
    spec.check(width, height)
    if spec.method == "DISSOLVE":
        x, y = np.meshgrid(np.arange(width, dtype=np.float32) + 0.5,
                           np.arange(height, dtype=np.float32) + 0.5)
        return (x, y), (x.copy(), y.copy())
    mid = spec.shape_at(w)
    if spec.method == "FEATURE":
        return tuple(feature_source_coords_many(width, height, [spec.source, spec.target], mid,
                                                spec.params, spec.tolerance))
    return (mesh_source_coords(width, height, spec.source, mid),
            mesh_source_coords(width, height, spec.target, mid))
