"""Read, write, back up and restore F-curve keys in bulk, and write cubic segments exactly as Bézier keys.

A cubic segment from frame f0 to f1 with end values v0, v1 and end slopes d0, d1 (value per frame) is
written as BEZIER keys whose handles sit at 1/3 and 2/3 of the interval: right handle of the first key
(f0 + h/3, v0 + d0·h/3), left handle of the second (f1 - h/3, v1 - d1·h/3). With the handles' frames
evenly spaced the Bézier's time is linear in its parameter, so Blender reproduces the cubic exactly
(up to float32). Handles are FREE so that Blender never recomputes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Iterable, Optional, Sequence

import bpy
import numpy as np

from .compat import action_slot_key, find_fcurve, remove_fcurve

_ENUM_PROPS = ("interpolation", "easing", "handle_left_type", "handle_right_type", "type")
_FLOAT_PROPS = ("back", "amplitude", "period")


@lru_cache(maxsize=None)
def _enum_values(prop: str) -> dict[str, int]:
    """Map enum names of a Keyframe property to the raw values foreach_get/set use."""
    return {item.identifier: item.value for item in bpy.types.Keyframe.bl_rna.properties[prop].enum_items}


@lru_cache(maxsize=None)
def _enum_names(prop: str) -> np.ndarray:
    """Raw value -> enum name of a Keyframe property, as an array to index with raw values."""
    values = _enum_values(prop)
    table = np.empty(max(values.values()) + 1, dtype=object)
    for name, raw in values.items():
        table[raw] = name
    return table


def _names_to_raw(prop: str, names: Sequence) -> np.ndarray:
    """Enum names (or raw values, as a .blend backup stores them) -> raw values."""
    if isinstance(names, np.ndarray) and names.dtype == np.int32:
        return names
    if len(names) and not isinstance(names[0], str):
        return np.asarray(names, dtype=np.int32)
    return np.fromiter(map(_enum_values(prop).__getitem__, names), dtype=np.int32, count=len(names))


def enum_raw(prop: str, names: Sequence) -> np.ndarray:
    """Raw values (int32) of a Keyframe enum property, from names or raw values."""
    return _names_to_raw(prop, names)


@dataclass
class KeyData:
    """Every per-key field of an F-curve, as arrays: enough to restore the keys exactly."""

    co: np.ndarray
    handle_left: np.ndarray
    handle_right: np.ndarray
    enums: dict[str, list[str]] = field(default_factory=dict)
    floats: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.co)

    @property
    def frames(self) -> np.ndarray:
        return self.co[:, 0]

    @property
    def values(self) -> np.ndarray:
        return self.co[:, 1]

    def to_dict(self) -> dict[str, Any]:
        """Plain lists of numbers, storable as an ID custom property and in a .blend.

        Enums are stored as Blender's raw values (those a .blend stores, stable across versions):
        an IDProperty int array is far cheaper than a list of strings.
        """
        return {
            "co": self.co.ravel().tolist(),
            "handle_left": self.handle_left.ravel().tolist(),
            "handle_right": self.handle_right.ravel().tolist(),
            **{name: _names_to_raw(name, values).tolist() for name, values in self.enums.items()},
            **{name: values.tolist() for name, values in self.floats.items()},
        }

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fields as float32/int32 numpy arrays: what a backup stores (one ID property array per field,
        set through the buffer protocol; exact, since Blender keeps keys in float32)."""
        def f32(values: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(values, dtype=np.float32).ravel()

        return {
            "co": f32(self.co), "handle_left": f32(self.handle_left), "handle_right": f32(self.handle_right),
            **{name: _names_to_raw(name, values) for name, values in self.enums.items()},
            **{name: f32(values) for name, values in self.floats.items()},
        }

    @classmethod
    def from_dict(cls, data: Any) -> "KeyData":
        """Inverse of to_dict and to_arrays (accepts the IDPropertyGroup Blender hands back)."""
        keys = cls.from_dict_raw(data)
        keys.enums = {name: _enum_names(name)[raw].tolist() for name, raw in keys.enums.items()}
        return keys

    @classmethod
    def from_dict_raw(cls, data: Any) -> "KeyData":
        """from_dict with enums left as Blender's raw values (int32 arrays, as write_keys takes them)."""
        def arr(name: str) -> np.ndarray:
            return np.array(data[name], dtype=np.float64).reshape(-1, 2)

        # np.array copies: a view by the buffer protocol would outlive the ID property once it is deleted
        enums = {name: _stored_enum(name, data[name]) for name in _ENUM_PROPS if name in data}
        floats = {name: np.array(data[name], dtype=np.float64) for name in _FLOAT_PROPS if name in data}
        return cls(arr("co"), arr("handle_left"), arr("handle_right"), enums, floats)


def _stored_enum(prop: str, values: Any) -> np.ndarray:
    """Raw values of a stored enum field: an ID property int array (read by the buffer protocol), or names."""
    if len(values) and isinstance(values[0], str):
        return _names_to_raw(prop, list(values))
    return np.array(values, dtype=np.int32)


def read_keys(fcurve: bpy.types.FCurve) -> KeyData:
    """All keys of `fcurve` with handles, interpolation, easing and types."""
    points = fcurve.keyframe_points
    n = len(points)

    def vec(name: str) -> np.ndarray:
        buf = np.empty(2 * n, dtype=np.float32)
        points.foreach_get(name, buf)
        return buf.reshape(n, 2).astype(np.float64)

    enums = {}
    for name in _ENUM_PROPS:
        buf = np.empty(n, dtype=np.int32)
        points.foreach_get(name, buf)
        enums[name] = _enum_names(name)[buf].tolist()
    floats = {}
    for name in _FLOAT_PROPS:
        buf = np.empty(n, dtype=np.float32)
        points.foreach_get(name, buf)
        floats[name] = buf.astype(np.float64)
    return KeyData(vec("co"), vec("handle_left"), vec("handle_right"), enums, floats)


def read_keys_raw(fcurve: bpy.types.FCurve) -> KeyData:
    """read_keys with enums as Blender's raw values (int32 arrays): no per-key name look-up."""
    points = fcurve.keyframe_points
    n = len(points)
    vec = np.empty((3, 2 * n), dtype=np.float32)
    for row, name in zip(vec, ("co", "handle_left", "handle_right")):
        points.foreach_get(name, row)
    vec = vec.astype(np.float64).reshape(3, n, 2)
    enums = {}
    for name in _ENUM_PROPS:
        enums[name] = np.empty(n, dtype=np.int32)
        points.foreach_get(name, enums[name])
    flt = np.empty((len(_FLOAT_PROPS), n), dtype=np.float32)
    for row, name in zip(flt, _FLOAT_PROPS):
        points.foreach_get(name, row)
    flt = flt.astype(np.float64)
    return KeyData(vec[0], vec[1], vec[2], enums, dict(zip(_FLOAT_PROPS, flt)))


_SELECT_PROPS = ("select_control_point", "select_left_handle", "select_right_handle")


def write_keys(fcurve: bpy.types.FCurve, keys: KeyData, current: Optional[KeyData] = None) -> None:
    """Replace every key of `fcurve` with `keys` (sorted by frame), exactly as given, keeping the selection.

    Keys at the frames and values the F-curve has already are changed in place, only in the fields that differ
    from `current` (the F-curve's keys as read, if the caller has them): their selection stays as it is. Otherwise
    the keys are rewritten; a key at a frame that had one keeps that key's selection, a new key takes that of
    the keys on both sides of it (selected only between two selected keys) or of its one neighbour.
    """
    if np.any(keys.frames[1:] < keys.frames[:-1]):
        keys = _reordered(keys, np.argsort(keys.frames, kind="stable"))
    arrays = keys.to_arrays()
    co = arrays["co"]
    fields = [(name, arrays[name]) for name in _FIELD_ORDER if name in arrays]
    points = fcurve.keyframe_points
    n, old_n = len(keys), len(points)
    before = current.to_arrays() if current is not None and len(current) == old_n else {}
    old_co = before.get("co")
    if old_co is None:
        old_co = np.empty(2 * old_n, dtype=np.float32)
        points.foreach_get("co", old_co)
    if n and n == old_n and co.tobytes() == old_co.tobytes():
        for name, arr in fields:                    # bytes: a cheaper test than np.array_equal on 100 keys
            if name not in before or arr.tobytes() != before[name].tobytes():
                points.foreach_set(name, arr)
        fcurve.update()
        return
    selection = _carried_selection(points, old_co[0::2], co[0::2]) if old_n and n else None
    points.clear()
    if n:
        points.add(n)
        points.foreach_set("co", co)
        for name, arr in fields:
            points.foreach_set(name, arr)
        if selection is not None:
            for name, flags in zip(_SELECT_PROPS, selection):
                if not flags.all():                     # added keys are selected already
                    points.foreach_set(name, flags)
    fcurve.update()


_FIELD_ORDER = ("handle_left", "handle_right") + _ENUM_PROPS + _FLOAT_PROPS
"""The fields write_keys sets after co, in this order."""


def _reordered(keys: KeyData, order: np.ndarray) -> KeyData:
    """`keys` with every field in the key order `order`."""
    return KeyData(keys.co[order], keys.handle_left[order], keys.handle_right[order],
                   {name: np.asarray(values)[order] for name, values in keys.enums.items()},
                   {name: np.asarray(values)[order] for name, values in keys.floats.items()})


def _carried_selection(points: Any, old_frames: np.ndarray, new_frames: np.ndarray) -> np.ndarray:
    """Selection flags (3, new keys) for keys at new_frames, carried over from the keys at old_frames (sorted)."""
    old = np.empty((len(_SELECT_PROPS), len(old_frames)), dtype=bool)
    for row, name in zip(old, _SELECT_PROPS):
        points.foreach_get(name, row)
    right = np.searchsorted(old_frames, new_frames)
    left = np.clip(right - 1, 0, len(old_frames) - 1)
    right = np.clip(right, 0, len(old_frames) - 1)
    exact = old_frames[right] == new_frames
    both = old[:, left] & old[:, right]
    # C order: foreach_set takes the buffer only if contiguous (a strided row goes key by key, 60x slower)
    return np.ascontiguousarray(np.where(exact, old[:, right], both))


def hermite_keys(
    frames: Sequence[float],
    values: Sequence[float],
    slopes_in: Sequence[float],
    slopes_out: Optional[Sequence[float]] = None,
    interpolation: Optional[Sequence[str]] = None,
    easing: Optional[Sequence[str]] = None,
) -> KeyData:
    """BEZIER keys whose segments are the cubic Hermite through (frame, value, slope) triples.

    `slopes_in` is the slope arriving at each key, `slopes_out` the slope leaving it (default: the
    same, i.e. C1). `interpolation[i]` / `easing[i]` set the mode of the segment that starts at key i.
    """
    f = np.asarray(frames, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    s_in = np.asarray(slopes_in, dtype=np.float64)
    s_out = s_in if slopes_out is None else np.asarray(slopes_out, dtype=np.float64)
    n = len(f)
    if not (len(v) == len(s_in) == len(s_out) == n):
        raise ValueError("frames, values and slopes must have the same length")
    if n == 0:
        raise ValueError("at least one key is needed")
    if not np.all(np.isfinite(np.concatenate([f, v, s_in, s_out]))):
        raise ValueError("frames, values and slopes must be finite")
    if n > 1 and np.any(np.diff(f) <= 0):
        raise ValueError("frames must be strictly increasing")
    h = np.diff(f)
    h_left = np.concatenate([[h[0] if n > 1 else 1.0], h]) / 3.0
    h_right = np.concatenate([h, [h[-1] if n > 1 else 1.0]]) / 3.0
    co = np.stack([f, v], axis=1)
    left = np.stack([f - h_left, v - s_in * h_left], axis=1)
    right = np.stack([f + h_right, v + s_out * h_right], axis=1)
    enums = {
        "interpolation": list(interpolation) if interpolation is not None else ["BEZIER"] * n,
        "easing": list(easing) if easing is not None else ["AUTO"] * n,
        "handle_left_type": ["FREE"] * n,
        "handle_right_type": ["FREE"] * n,
        "type": ["KEYFRAME"] * n,
    }
    return KeyData(co, left, right, enums, {})


def splice_keys(existing: KeyData, new: KeyData, frame_start: float, frame_end: float) -> KeyData:
    """`existing` with its keys inside [frame_start, frame_end] replaced by `new`."""
    keep = (existing.frames < frame_start) | (existing.frames > frame_end)

    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.concatenate([a[keep], b], axis=0)

    idx = np.flatnonzero(keep)
    enums = {}
    for name in _ENUM_PROPS:
        if name in existing.enums and name in new.enums:
            enums[name] = [existing.enums[name][i] for i in idx] + list(new.enums[name])
    floats = {}
    for name in _FLOAT_PROPS:
        if name in existing.floats and name in new.floats:
            floats[name] = cat(existing.floats[name], new.floats[name])
    return KeyData(cat(existing.co, new.co), cat(existing.handle_left, new.handle_left),
                   cat(existing.handle_right, new.handle_right), enums, floats)


def evaluate(fcurve: bpy.types.FCurve, frames: np.ndarray) -> np.ndarray:
    """Blender's own evaluation of `fcurve` at each frame (float64 array)."""
    return np.fromiter((fcurve.evaluate(float(x)) for x in frames), dtype=np.float64, count=len(frames))


BACKUP_PROP = "keyanim_backup"


def backup_keys(fcurve: bpy.types.FCurve, action: bpy.types.Action, key: str,
                data: Optional[KeyData] = None) -> None:
    """Store the keys of `fcurve` (or `data`, read from it already) on `action` under `key`, once:
    the first backup is the original."""
    store = action.get(BACKUP_PROP)
    if store is None:
        action[BACKUP_PROP] = {}
        store = action[BACKUP_PROP]
    if key not in store:
        store[key] = (data if data is not None else read_keys_raw(fcurve)).to_arrays()


def original_keys(fcurve: bpy.types.FCurve, action: bpy.types.Action, key: str) -> KeyData:
    """The keys a re-interpolation starts from: the ones backed up under `key` if KeyAnim already rewrote
    `fcurve`, else its keys now (so re-applying never compounds)."""
    store = action.get(BACKUP_PROP)
    if store is not None and key in store:
        return KeyData.from_dict(store[key])
    return read_keys(fcurve)


def keys_in_range(frames: np.ndarray, values: np.ndarray, frame_range: Optional[tuple[float, float]],
                  what: str, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The keys (frames, values) within `frame_range` (± tol; all keys without a range); ValueError
    "<what> in the frame range" unless at least two are left."""
    if frame_range is not None:
        inside = (frames >= frame_range[0] - tol) & (frames <= frame_range[1] + tol)
        frames, values = frames[inside], values[inside]
    if len(frames) < 2:
        raise ValueError(f"{what} in the frame range, found {len(frames)}")
    return frames, values


def restore_keys(fcurve: bpy.types.FCurve, action: bpy.types.Action, key: str) -> bool:
    """Put back the keys stored by backup_keys and forget the backup; False if there was none."""
    store = action.get(BACKUP_PROP)
    if store is None or key not in store:
        return False
    write_keys(fcurve, KeyData.from_dict_raw(store[key]))
    del store[key]
    return True


def restore_channels(id_data: bpy.types.ID, channels: Iterable[tuple[str, int]]) -> bool:
    """Put back the backed-up keys of the F-curves (data path, index) of id_data; F-curves left without keys
    are removed. False if none had a backup."""
    action = id_data.animation_data.action if id_data.animation_data else None
    found = False
    for data_path, index in channels:
        fcurve = find_fcurve(id_data, data_path, index) if action else None
        if fcurve is not None and restore_keys(fcurve, action, fcurve_key(id_data, fcurve)):
            found = True
            if not len(fcurve.keyframe_points):
                remove_fcurve(id_data, fcurve)
    return found


def fcurve_key(id_data: bpy.types.ID, fcurve: bpy.types.FCurve) -> str:
    """Name of one F-curve's backup: action slot, data path and index."""
    return f"{action_slot_key(id_data)}|{fcurve.data_path}|{fcurve.array_index}"
