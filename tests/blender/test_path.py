"""Path interpolation and arc-length retiming inside Blender, measured on the evaluated world position."""

from __future__ import annotations

import types

import bpy
import numpy as np
import pytest

from .conftest import module
from .layout_stub import Layout

SUB = 20
KEYS = [(1, (0.0, 0.0, 0.0)), (9, (3.0, 1.0, 0.0)), (25, (5.0, 4.0, 1.0)), (34, (2.0, 6.0, 2.0)),
        (52, (0.0, 3.0, 0.5)), (61, (1.0, 1.0, 1.0))]


def _keyed(name: str = "Mover", keyset=KEYS) -> bpy.types.Object:
    """An empty keyed on location with Blender's default (auto-clamped Bézier) keys."""
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    for frame, loc in keyset:
        obj.location = loc
        obj.keyframe_insert("location", frame=frame)
    return obj


def _world(obj: bpy.types.Object, frames: np.ndarray) -> np.ndarray:
    """Evaluated world positions at (sub)frames, via frame_set."""
    scene = bpy.context.scene
    out = np.empty((len(frames), 3))
    for i, f in enumerate(frames):
        whole = int(np.floor(f))
        scene.frame_set(whole, subframe=float(f - whole))
        out[i] = obj.matrix_world.translation
    return out


def _path(obj: bpy.types.Object):
    """The core's exact evaluator of the object's location keys as they are now."""
    path_ops = module("operators.path")
    return path_ops.read_channels(bpy.context, obj.name, "location", "none").path


def _distance_to(points: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline through a dense sampling of a curve (nearest vertex's two segments)."""
    out = np.empty(len(points))
    for i in range(0, len(points), 64):
        chunk = points[i:i + 64]
        k = np.argmin(np.linalg.norm(chunk[:, None, :] - dense[None, :, :], axis=2), axis=1)
        best = np.full(len(chunk), np.inf)
        for a, b in ((np.maximum(k - 1, 0), k), (k, np.minimum(k + 1, len(dense) - 1))):
            seg = dense[b] - dense[a]
            w = np.clip(np.einsum("ij,ij->i", chunk - dense[a], seg) / np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300), 0, 1)
            best = np.minimum(best, np.linalg.norm(chunk - dense[a] - w[:, None] * seg, axis=1))
        out[i:i + 64] = best
    return out


def _fcurves(obj):
    return [module("keyanim_addon.blender.compat").find_fcurve(obj, "location", i) for i in range(3)]


def test_core_channel_equals_blender_fcurve_evaluation(clean_scene) -> None:
    """BlenderChannel (float64) agrees with FCurve.evaluate on auto-clamped keys to float32 (≤ 2e-6 of range)."""
    obj = _keyed()
    keys = module("keyanim_addon.blender.keys")
    blending = module("keyanim_addon.core.path.blending")
    t = np.linspace(1, 61, 60 * SUB + 1)
    for fc in _fcurves(obj):
        data = keys.read_keys(fc)
        ch = blending.BlenderChannel(data.co, data.handle_left, data.handle_right,
                                     tuple(data.enums["interpolation"]), tuple(data.enums["easing"]))
        ref = keys.evaluate(fc, t)
        assert np.max(np.abs(ch.evaluate(t) - ref)) <= 2e-6 * max(1.0, np.ptp(ref))


def _speed_errors(obj, original, f0, f1, distance, corners=()):
    """Measured max speed deviation (fraction of peak target), max path distance (fraction of bbox diag).

    Speed: central differences over ±1/4 frame of the world position at 20 subframes per frame, against the
    same central difference of the target distance travelled, `distance(F)`.
    """
    t = np.arange(f0 * SUB, f1 * SUB + 1) / SUB
    pos = _world(obj, t)
    q = SUB // 4
    speed = np.linalg.norm(pos[2 * q:] - pos[:-2 * q], axis=1) / (2 * q / SUB)
    target = (distance(t[2 * q:]) - distance(t[:-2 * q])) / (2 * q / SUB)
    # A window straddling a corner of the path measures the chord across it, not the speed: skip those.
    mid = t[q:-q]
    keep = np.all(np.abs(mid[:, None] - np.asarray(corners, dtype=float)[None, :]) >= q / SUB, axis=1) \
        if len(corners) else np.ones(len(mid), dtype=bool)
    speed, target = speed[keep], target[keep]
    dev = float(np.max(np.abs(speed - target)) / np.max(target))
    dense_t = np.linspace(f0, f1, 60001)
    dense = original.evaluate(dense_t)
    diag = float(np.linalg.norm(np.ptp(dense, axis=0)))
    dist = float(np.max(_distance_to(pos[::3], dense))) / diag
    return dev, dist


def test_retime_constant_speed_default_bound(clean_scene, keyanim) -> None:
    """CONSTANT: measured speed within 0.5 % of L/(frames), path within 1e-4 of its diagonal, fewer keys than frames."""
    obj = _keyed()
    arclength = module("keyanim_addon.core.path.arclength")
    original = _path(obj)
    length = arclength.arc_length(original, 1, 61, "GAUSS").length
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name, speed="CONSTANT") == {"FINISHED"}
    dev, dist = _speed_errors(obj, original, 1, 61, lambda f: length * (f - 1) / 60)
    n_keys = len(_fcurves(obj)[0].keyframe_points)
    print(f"CONSTANT: speed dev {dev:.4%}, path {dist:.2e} of diag, {n_keys} keys for 60 frames")
    assert dev <= 0.005
    assert dist <= 1e-4
    assert n_keys < 60
    assert abs(obj["keyanim_retime"]["frame_end"] - 61) < 1e-9
    bpy.context.scene.frame_set(61)
    assert np.allclose(obj.matrix_world.translation, KEYS[-1][1], atol=1e-5)


def test_retime_ease_durations_follow_kinegraph_profile(clean_scene, keyanim) -> None:
    """EASE 12 in / 8 out: speed = L·dα/dF of kinegraph.ease_duration_profile within 0.5 % of the peak (GAUSS and CHORDS)."""
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    arclength = module("keyanim_addon.core.path.arclength")
    for method in ("GAUSS", "CHORDS"):
        for item in list(bpy.data.objects):
            bpy.data.objects.remove(item)
        obj = _keyed()
        original = _path(obj)
        length = arclength.arc_length(original, 1, 61, "GAUSS").length
        result = bpy.ops.keyanim.retime_by_arclength(object=obj.name, speed="EASE", ease_in_frames=12,
                                                     ease_out_frames=8, method=method)
        assert result == {"FINISHED"}
        dev, dist = _speed_errors(obj, original, 1, 61, lambda f: length * kinegraph.ease_duration_profile(
            f - 1, 12, 8, 60))
        print(f"EASE {method}: speed dev {dev:.4%} of peak, path {dist:.2e} of diag")
        assert dev <= 0.005 and dist <= 1e-4


def test_partial_range_keeps_the_motion_outside(clean_scene, keyanim) -> None:
    """Retime 5..40 (not on keys): outside that range Blender's evaluation is unchanged (≤ 1e-5), inside constant speed."""
    obj = _keyed()
    keys = module("keyanim_addon.blender.keys")
    outside = np.concatenate([np.linspace(1, 5, 41), np.linspace(40, 61, 211)])
    before = np.stack([keys.evaluate(fc, outside) for fc in _fcurves(obj)], axis=1)
    arclength = module("keyanim_addon.core.path.arclength")
    original = _path(obj)
    length = arclength.arc_length(original, 5, 40, "GAUSS").length
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name, use_frame_range=True, frame_start=5,
                                               frame_end=40) == {"FINISHED"}
    after = np.stack([keys.evaluate(fc, outside) for fc in _fcurves(obj)], axis=1)
    assert np.max(np.abs(after - before)) <= 1e-5
    dev, dist = _speed_errors(obj, original, 5, 40, lambda f: length * (f - 5) / 35)
    assert dev <= 0.005 and dist <= 1e-4


@pytest.mark.parametrize("mode", ["LINEAR", "SINE", "QUADRATIC", "CUBIC", "HERMITE", "PARABOLIC", "CATMULL_ROM",
                                  "BEZIER", "BSPLINE"])
def test_interpolate_path_written_exactly(clean_scene, keyanim, mode: str) -> None:
    """Each mode: the evaluated world position at 20 subframes per frame equals the core curve (≤ 2e-6 of range).

    BEZIER with more than 4 keys is fitted: within its bound, 1e-4 of the keyed path's diagonal (measured 5e-4 abs).
    """
    keyset = KEYS + [(70, (2.0, 0.0, 0.0))] if mode in ("QUADRATIC", "CUBIC") else KEYS
    obj = _keyed(keyset=keyset)
    blending = module("keyanim_addon.core.path.blending")
    frames = np.array([k for k, _ in keyset], float)
    values = np.array([v for _, v in keyset])
    keyed = _path(obj).evaluate(np.linspace(frames[0], frames[-1], 4001))
    assert bpy.ops.keyanim.interpolate_path(object=obj.name, mode=mode) == {"FINISHED"}
    if mode == "BEZIER":
        ref_fn = lambda f: blending.bezier(values, (f - frames[0]) / (frames[-1] - frames[0]))
        tol = 1e-4 * np.linalg.norm(np.ptp(keyed, axis=0)) + 2e-6 * 6
    else:
        seg = blending.path_segments(mode, frames, values, 0.0, "CENTRIPETAL")
        ref_fn = seg.evaluate
        tol = 2e-6 * 6
    t = np.arange(frames[0] * SUB, frames[-1] * SUB + 1) / SUB
    err = np.max(np.linalg.norm(_world(obj, t) - ref_fn(t), axis=1))
    print(f"{mode}: max |Blender - core| = {err:.2e}")
    assert err <= tol
    if mode == "SINE":
        assert all(k.interpolation == "SINE" and k.easing == "EASE_IN_OUT" for k in _fcurves(obj)[0].keyframe_points[:-1])


def test_interpolate_merges_channels_keyed_at_different_frames(clean_scene, keyanim) -> None:
    """x keyed at 1, 20, 40 and y at 1, 10, 40: after HERMITE both have keys at 1, 10, 20, 40 through the old values."""
    obj = bpy.data.objects.new("Split", None)
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in ((1, 0.0), (20, 4.0), (40, 1.0)):
        obj.location.x = x
        obj.keyframe_insert("location", index=0, frame=frame)
    for frame, y in ((1, 0.0), (10, 2.0), (40, 3.0)):
        obj.location.y = y
        obj.keyframe_insert("location", index=1, frame=frame)
    keys = module("keyanim_addon.blender.keys")
    compat = module("keyanim_addon.blender.compat")
    fx, fy = compat.find_fcurve(obj, "location", 0), compat.find_fcurve(obj, "location", 1)
    merged = np.array([1.0, 10.0, 20.0, 40.0])
    before = np.stack([keys.evaluate(fx, merged), keys.evaluate(fy, merged)], axis=1)
    assert bpy.ops.keyanim.interpolate_path(object=obj.name, mode="HERMITE") == {"FINISHED"}
    for fc in (fx, fy):
        assert np.allclose(keys.read_keys(fc).frames, merged)
    after = np.stack([keys.evaluate(fx, merged), keys.evaluate(fy, merged)], axis=1)
    assert np.max(np.abs(after - before)) < 1e-5
    assert compat.find_fcurve(obj, "location", 2) is None


def _snapshot(obj) -> list:
    """Every key field of the location F-curves, NaN-safe for comparison (NaN written as the string 'nan')."""
    keys = module("keyanim_addon.blender.keys")
    out = []
    for fc in _fcurves(obj):
        if fc is not None:
            data = keys.read_keys(fc).to_dict()
            out.append({k: ["nan" if isinstance(x, float) and x != x else x for x in v] for k, v in data.items()})
    return out


def test_bad_input_cancels_and_changes_nothing(clean_scene, keyanim) -> None:
    """Single key, range outside the keys, zero-length path, NaN key, unknown object: CANCELLED, keys unchanged."""
    single = _keyed("Single", KEYS[:1])
    still = _keyed("Still", [(1, (1.0, 1.0, 1.0)), (20, (1.0, 1.0, 1.0))])
    mover = _keyed("Mover2")
    nan = _keyed("NaN")
    _fcurves(nan)[0].keyframe_points[2].co = (25.0, float("nan"))
    cases = [
        (single, dict(), "interpolate_path"), (single, dict(), "retime_by_arclength"),
        (still, dict(), "retime_by_arclength"),
        (mover, dict(use_frame_range=True, frame_start=-10, frame_end=30), "retime_by_arclength"),
        (mover, dict(use_frame_range=True, frame_start=30, frame_end=30), "retime_by_arclength"),
        (nan, dict(), "retime_by_arclength"), (nan, dict(), "interpolate_path"),
        (mover, dict(data_path="rotation_mode"), "retime_by_arclength"),
    ]
    for obj, kwargs, name in cases:
        before = _snapshot(obj)
        with pytest.raises(RuntimeError):
            getattr(bpy.ops.keyanim, name)(object=obj.name, **kwargs)
        assert _snapshot(obj) == before
    with pytest.raises(RuntimeError, match="no object"):
        bpy.ops.keyanim.retime_by_arclength(object="Nobody")


def test_reapply_and_restore(clean_scene, keyanim) -> None:
    """Retiming twice starts from the same keys (same result); the API chains interpolate and retime; restore undoes both."""
    obj = _keyed()
    original = _snapshot(obj)
    bpy.ops.keyanim.retime_by_arclength(object=obj.name)
    once = _snapshot(obj)
    bpy.ops.keyanim.retime_by_arclength(object=obj.name)
    assert _snapshot(obj) == once
    keyanim.interpolate_path(obj.name, "CATMULL_ROM")
    assert obj["keyanim_path"]["mode"] == "CATMULL_ROM"
    keyanim.retime_by_arclength(obj.name, "CONSTANT")
    assert obj["keyanim_retime"]["speed"] == "CONSTANT"
    assert bpy.ops.keyanim.path_restore(object=obj.name) == {"FINISHED"}
    assert _snapshot(obj) == original


def test_speed_graph_shows_constant_speed_after_retime(clean_scene, keyanim) -> None:
    """The panel's speed picture: spread of speed > 30 % before, < 1 % after a CONSTANT retime."""
    obj = _keyed()
    path_ops = module("operators.path")
    _, _, before = path_ops.speed_graph(obj)
    bpy.ops.keyanim.retime_by_arclength(object=obj.name)
    node, _, after = path_ops.speed_graph(obj)
    assert before > 0.3 and after < 0.01
    assert len(node.mapping.curves[0].points) == path_ops.GRAPH_POINTS
    ys = [p.location[1] for p in node.mapping.curves[0].points]
    assert min(ys[2:-2]) > 0.99 and max(ys) <= 1.0
    assert hasattr(bpy.types, "KEYANIM_PT_path")
    settings = bpy.context.scene.keyanim.path
    assert (settings.mode, settings.speed, settings.method) == ("CATMULL_ROM", "CONSTANT", "GAUSS")
    menu = bpy.types.VIEW3D_MT_object_animation._dyn_ui_initialize()
    assert any(getattr(f, "__module__", "").endswith("keyanim_addon.ui.path") for f in menu)


def _follow_path_rig() -> tuple[bpy.types.Object, bpy.types.Object]:
    """A 3D Bézier curve and an empty on it (Follow Path, Fixed Position), offset factor keyed 0 → 1 (eased)."""
    track = _track()
    rider = bpy.data.objects.new("Rider", None)
    bpy.context.scene.collection.objects.link(rider)
    con = rider.constraints.new("FOLLOW_PATH")
    con.target = track
    con.use_fixed_location = True
    for frame, value in ((1, 0.0), (61, 1.0)):
        con.offset_factor = value
        rider.keyframe_insert('constraints["Follow Path"].offset_factor', frame=frame)
    return track, rider


def test_follow_path_offset_retimed_to_constant_speed(clean_scene, keyanim) -> None:
    """Follow Path (fixed position, eased offset keys): after the retime the world speed is constant within 0.5 %."""
    _, rider = _follow_path_rig()
    rider_ops = module("keyanim_addon.blender.path.rider")
    t = np.arange(1 * SUB, 61 * SUB + 1) / SUB
    q = SUB // 4

    def deviation() -> float:
        pos = _world(rider, t)
        speed = np.linalg.norm(pos[2 * q:] - pos[:-2 * q], axis=1) / (2 * q / SUB)
        length = np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
        return float(np.max(np.abs(speed / (length / 60) - 1))), pos

    before, _ = deviation()
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    after, pos = deviation()
    fc = module("keyanim_addon.blender.compat").find_fcurve(rider, 'constraints["Follow Path"].offset_factor', 0)
    follow = rider_ops.follow_path_offset(bpy.context, rider.name)
    track = rider_ops.sample_follow_path(bpy.context, follow[0], follow[1], np.linspace(0, 1, 4001))
    diag = float(np.linalg.norm(np.ptp(track, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track))) / diag
    print(f"Follow Path: speed dev {before:.2%} -> {after:.3%}, {len(fc.keyframe_points)} keys, path {dist:.1e}")
    assert before > 0.3
    assert after <= 0.005
    assert dist <= 1e-4
    assert len(fc.keyframe_points) < 60
    bpy.context.scene.frame_set(61)
    assert np.allclose(rider.matrix_world.translation, track[-1], atol=1e-4)
    rider.constraints["Follow Path"].use_fixed_location = False
    with pytest.raises(RuntimeError, match="no path animation"):
        bpy.ops.keyanim.retime_by_arclength(object=rider.name)


def test_retime_a_path_that_stops_at_every_key(clean_scene, keyanim) -> None:
    """SINE interpolation stops at every key (corners); the constant-speed retime runs through them at 0.5 %.

    A key sits exactly where the retimed motion passes each corner (keys of the new F-curves at the old positions).
    """
    obj = _keyed()
    arclength = module("keyanim_addon.core.path.arclength")
    assert bpy.ops.keyanim.interpolate_path(object=obj.name, mode="SINE") == {"FINISHED"}
    original = _path(obj)
    length = arclength.arc_length(original, 1, 61, "GAUSS").length
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name) == {"FINISHED"}
    keys = module("keyanim_addon.blender.keys")
    new = np.stack([keys.read_keys(fc).values for fc in _fcurves(obj)], axis=1)
    frames = keys.read_keys(_fcurves(obj)[0]).frames
    at_key = np.min(np.linalg.norm(new[:, None, :] - np.array([v for _, v in KEYS])[None], axis=2), axis=1) < 1e-5
    corners = frames[at_key]
    assert len(corners) == len(KEYS)
    dev, dist = _speed_errors(obj, original, 1, 61, lambda f: length * (f - 1) / 60, corners)
    print(f"SINE then CONSTANT: speed dev {dev:.3%} (windows over the {len(corners) - 2} corners skipped), path {dist:.1e}")
    assert dev <= 0.005 and dist <= 1e-4


def test_coarse_chords_report_their_speed_error(clean_scene, keyanim) -> None:
    """CHORDS with 16 samples cannot time the path to 0.5 %: the keys are written, the recipe holds the real error."""
    obj = _keyed()
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name, method="CHORDS", chord_samples=16) == {"FINISHED"}
    recipe = obj["keyanim_retime"]
    assert recipe["speed_error"] > 0.005
    assert "over the" in bpy.context.scene.keyanim.last_report


def test_retime_kinegraph_quadratic_ease(clean_scene, keyanim) -> None:
    """KINEGRAPH EASE_IN_OUT QUADRATIC (course's corrected formula, kink at T = ½): distance L·α(T) within 0.5 %."""
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    arclength = module("keyanim_addon.core.path.arclength")
    obj = _keyed()
    original = _path(obj)
    length = arclength.arc_length(original, 1, 61, "GAUSS").length
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name, speed="KINEGRAPH", kinegraph="EASE_IN_OUT",
                                               shape="QUADRATIC") == {"FINISHED"}
    dev, dist = _speed_errors(obj, original, 1, 61, lambda f: length * kinegraph.alpha(
        "EASE_IN_OUT", (f - 1) / 60, shape="QUADRATIC"))
    print(f"KINEGRAPH quadratic ease: speed dev {dev:.3%} of peak, path {dist:.1e}")
    assert dev <= 0.005 and dist <= 1e-4


def _track(name: str = "Track") -> bpy.types.Object:
    """The 3D Bézier curve of the Follow Path tests (AUTO handles: uneven parametrization)."""
    data = bpy.data.curves.new(name, "CURVE")
    data.dimensions = "3D"
    spline = data.splines.new("BEZIER")
    points = [(0, 0, 0), (3, 1, 0), (4, 4, 1), (1, 5, 2), (-2, 3, 0.5)]
    spline.bezier_points.add(len(points) - 1)
    for bp, co in zip(spline.bezier_points, points):
        bp.co = co
        bp.handle_left_type = bp.handle_right_type = "AUTO"
    track = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(track)
    return track


def _rider(track: bpy.types.Object, name: str = "Rider", offset: float = 0.0) -> bpy.types.Object:
    """An empty on the track, Follow Path with Fixed Position off (Blender's default)."""
    rider = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(rider)
    con = rider.constraints.new("FOLLOW_PATH")
    con.target = track
    con.offset = offset
    return rider


def _animate_path(rider: bpy.types.Object) -> bpy.types.FCurve:
    """Blender's Animate Path on the rider's Follow Path (a Generator on the curve's eval_time); its F-curve."""
    con = rider.constraints["Follow Path"]
    bpy.context.view_layer.objects.active = rider
    with bpy.context.temp_override(object=rider, active_object=rider, constraint=con):
        assert bpy.ops.constraint.followpath_path_animate(constraint=con.name, owner="OBJECT") == {"FINISHED"}
    return module("keyanim_addon.blender.compat").find_fcurve(con.target.data, "eval_time", 0)


def _generator_frames(track: bpy.types.Object, eval_fc: bpy.types.FCurve) -> tuple[float, float]:
    """The frames over which Animate Path's Generator takes eval_time through the curve's path duration."""
    f0 = bpy.context.scene.frame_start
    return f0, f0 + track.data.path_duration * (eval_fc.evaluate(f0 + 1) - eval_fc.evaluate(f0)) ** -1


def _state(rider: bpy.types.Object, track: bpy.types.Object) -> dict:
    """What a retime may change and a restore must give back exactly."""
    keys = module("keyanim_addon.blender.keys")
    compat = module("keyanim_addon.blender.compat")
    bpy.context.scene.frame_set(1)      # animated properties hold their value at one frame
    con = rider.constraints["Follow Path"]
    out = {"fixed": con.use_fixed_location, "factor": con.offset_factor, "offset": con.offset,
           "anim": rider.animation_data is not None, "props": sorted(rider.keys())}
    for owner, path in ((rider, 'constraints["Follow Path"].offset_factor'), (rider, 'constraints["Follow Path"].offset'),
                        (track.data, "eval_time")):
        fc = compat.find_fcurve(owner, path, 0)
        out[path] = None if fc is None else (keys.read_keys(fc).to_dict(), [m.type for m in fc.modifiers])
    return out


def _rider_speed(rider: bpy.types.Object, f0: float, f1: float) -> tuple[float, np.ndarray]:
    """Max deviation of the measured world speed (±1/4 frame, 20 subframes) from constant length/(f1 - f0)."""
    t = np.arange(f0 * SUB, f1 * SUB + 1) / SUB
    q = SUB // 4
    pos = _world(rider, t)
    speed = np.linalg.norm(pos[2 * q:] - pos[:-2 * q], axis=1) / (2 * q / SUB)
    length = np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
    return float(np.max(np.abs(speed / (length / (f1 - f0)) - 1))), pos


def _rider_profile(rider: bpy.types.Object, f0: float, f1: float, alpha) -> tuple[float, np.ndarray]:
    """Max deviation of the measured world speed from L·dα/dF (same differences), fraction of the peak target."""
    t = np.arange(f0 * SUB, f1 * SUB + 1) / SUB
    q = SUB // 4
    pos = _world(rider, t)
    speed = np.linalg.norm(pos[2 * q:] - pos[:-2 * q], axis=1) / (2 * q / SUB)
    length = np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
    target = length * (alpha(t[2 * q:]) - alpha(t[:-2 * q])) / (2 * q / SUB)
    return float(np.max(np.abs(speed - target)) / np.max(target)), pos


def _track_samples(rider: bpy.types.Object, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    rider_ops = module("keyanim_addon.blender.path.rider")
    follow = rider_ops.follow_path_offset(bpy.context, rider.name)
    return rider_ops.sample_follow_path(bpy.context, follow.channels, follow.con, np.linspace(lo, hi, 4001))


def _factor_fcurve(rider):
    return module("keyanim_addon.blender.compat").find_fcurve(rider, 'constraints["Follow Path"].offset_factor', 0)


def test_follow_path_semantics_without_fixed_position(clean_scene, keyanim) -> None:
    """Fixed Position off: the rider sits where Fixed Position with factor (eval_time - offset)/path_duration puts it."""
    track = _track()
    rider = _rider(track, offset=7.0)
    track.data.path_duration = 80
    track.data.eval_time = 0.0
    track.data.keyframe_insert("eval_time", frame=1)
    track.data.eval_time = 95.0
    track.data.keyframe_insert("eval_time", frame=61)
    rider_ops = module("keyanim_addon.blender.path.rider")
    follow = rider_ops.follow_path_offset(bpy.context, rider.name)
    assert follow.switch and follow.exact
    t = np.arange(1 * SUB, 61 * SUB + 1, 7) / SUB
    pos = _world(rider, t)
    factor = follow.factor(t)[:, 0]
    assert factor.min() < 0 and factor.max() > 1        # past both ends: Blender extrapolates, so does the factor
    ref = np.array([rider_ops.sample_follow_path(bpy.context, follow.channels, follow.con, [f])[0] for f in factor])
    print(f"Follow Path (eval_time - offset)/path_duration: max |Blender - factor| = {np.max(np.abs(pos - ref)):.1e}")
    assert np.max(np.abs(pos - ref)) <= 1e-5
    track.data.use_path_clamp = True
    follow = rider_ops.follow_path_offset(bpy.context, rider.name)
    pos = _world(rider, t)
    factor = follow.factor(t)[:, 0]
    assert factor.min() == 0 and factor.max() == 1
    ref = np.array([rider_ops.sample_follow_path(bpy.context, follow.channels, follow.con, [f])[0] for f in factor])
    assert np.max(np.abs(pos - ref)) <= 1e-5


def test_follow_path_eval_time_keys_retimed_and_restored(clean_scene, keyanim) -> None:
    """Fixed Position off, the curve's Evaluation Time keyed 0 → 100 (eased): switched to Fixed Position with a keyed
    offset factor, constant speed within 0.5 %, on the curve, fewer keys than frames; restore gives everything back."""
    track = _track()
    rider = _rider(track)
    for frame, value in ((1, 0.0), (61, 100.0)):
        track.data.eval_time = value
        track.data.keyframe_insert("eval_time", frame=frame)
    original = _state(rider, track)
    before, _ = _rider_speed(rider, 1, 61)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    report = bpy.context.scene.keyanim.last_report
    assert "Fixed Position" in report
    con = rider.constraints["Follow Path"]
    assert con.use_fixed_location
    after, pos = _rider_speed(rider, 1, 61)
    track_pts = _track_samples(rider)
    diag = float(np.linalg.norm(np.ptp(track_pts, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track_pts))) / diag
    n = len(_factor_fcurve(rider).keyframe_points)
    print(f"Follow Path eval_time keys: speed dev {before:.2%} -> {after:.3%}, {n} keys, path {dist:.1e}; {report}")
    assert before > 0.3 and after <= 0.005 and dist <= 1e-4 and n < 60
    assert np.allclose(pos[0], track_pts[0], atol=1e-4) and np.allclose(pos[-1], track_pts[-1], atol=1e-4)
    once = _state(rider, track)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}   # re-apply: same keys
    assert _state(rider, track) == once
    eased = bpy.ops.keyanim.retime_by_arclength(object=rider.name, speed="EASE", ease_in_frames=12, ease_out_frames=8)
    assert eased == {"FINISHED"}
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original
    _, back = _rider_speed(rider, 1, 61)
    assert np.max(np.abs(back - _rider_speed_positions_reference(track, rider))) <= 1e-6


def _rider_speed_positions_reference(track, rider):
    """The same positions recomputed from scratch (the restore left nothing behind that moves the rider)."""
    return _world(rider, np.arange(1 * SUB, 61 * SUB + 1) / SUB)


def test_follow_path_animate_path_shared_curve(clean_scene, keyanim) -> None:
    """Animate Path (a Generator modifier on eval_time, no keys) on a curve two riders follow: the retimed rider
    eases in and out (12/8 frames) over the frames it is on the curve; the other rider and the curve are untouched.

    (Blender's path is resampled by length, so a linear eval_time already moves at constant speed.)"""
    track = _track()
    rider = _rider(track)
    other = _rider(track, "Other", offset=20.0)
    eval_fc = _animate_path(rider)
    assert len(eval_fc.keyframe_points) == 0 and eval_fc.modifiers[0].type == "GENERATOR"
    f0, f1 = _generator_frames(track, eval_fc)
    original = _state(rider, track)
    t_other = np.arange(1 * SUB, 150 * SUB + 1, 3) / SUB
    other_before = _world(other, t_other)
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    profile = lambda f: kinegraph.ease_duration_profile(f - f0, 12, 8, f1 - f0)
    before, _ = _rider_profile(rider, f0, f1, profile)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name, speed="EASE", ease_in_frames=12,
                                               ease_out_frames=8) == {"FINISHED"}
    recipe = rider["keyanim_retime"]
    assert abs(recipe["frame_start"] - f0) < 1e-3 and abs(recipe["frame_end"] - f1) < 1e-3
    after, pos = _rider_profile(rider, f0, f1, profile)
    track_pts = _track_samples(rider)
    diag = float(np.linalg.norm(np.ptp(track_pts, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track_pts))) / diag
    n = len(_factor_fcurve(rider).keyframe_points)
    print(f"Follow Path Animate Path, EASE 12/8: frames {f0:g}-{f1:g}, speed dev from the profile {before:.2%} -> "
          f"{after:.3%} of peak, {n} keys, path {dist:.1e}")
    assert before > 0.1 and after <= 0.005 and dist <= 1e-4 and n < f1 - f0
    assert np.max(np.abs(_world(other, t_other) - other_before)) == 0
    assert not other.constraints["Follow Path"].use_fixed_location
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original


def test_follow_path_keyed_offset_partial_range(clean_scene, keyanim) -> None:
    """Fixed Position off, no path animation, the offset (frames) keyed 0, -30, -100: retiming 10..50 keeps the motion
    outside (≤ 1e-5) and is constant speed inside; restore gives the offset keys and settings back."""
    track = _track()
    rider = _rider(track)
    con = rider.constraints["Follow Path"]
    for frame, value in ((1, 0.0), (25, -30.0), (61, -100.0)):
        con.offset = value
        rider.keyframe_insert('constraints["Follow Path"].offset', frame=frame)
    original = _state(rider, track)
    outside = np.concatenate([np.linspace(1, 10, 91), np.linspace(50, 61, 111)])
    before_out = _world(rider, outside)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name, use_frame_range=True, frame_start=10,
                                               frame_end=50) == {"FINISHED"}
    assert con.use_fixed_location
    moved = float(np.max(np.abs(_world(rider, outside) - before_out)))
    after, _ = _rider_speed(rider, 10, 50)
    print(f"Follow Path keyed offset, frames 10-50: speed dev {after:.3%}, outside moved {moved:.1e}")
    assert after <= 0.005 and moved <= 1e-5
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original


def test_follow_path_bad_input_changes_nothing(clean_scene, keyanim) -> None:
    """No path animation and no keyed offset; a curve time that goes back and forth; part of a Generator-driven
    range: ERROR, CANCELLED, nothing changed."""
    track = _track()
    still = _rider(track, "Still")
    state = _state(still, track)
    with pytest.raises(RuntimeError, match="no path animation"):
        bpy.ops.keyanim.retime_by_arclength(object=still.name)
    assert _state(still, track) == state
    for frame, value in ((1, 0.0), (30, 80.0), (61, 20.0)):
        track.data.eval_time = value
        track.data.keyframe_insert("eval_time", frame=frame)
    state = _state(still, track)
    with pytest.raises(RuntimeError, match="back and forth"):
        bpy.ops.keyanim.retime_by_arclength(object=still.name)
    assert _state(still, track) == state
    fc = module("keyanim_addon.blender.compat").find_fcurve(track.data, "eval_time", 0)
    fc.keyframe_points[2].co = (61.0, 100.0)
    fc.update()
    both = _rider(track, "Both")
    both.constraints["Follow Path"].offset = 0.0
    both.keyframe_insert('constraints["Follow Path"].offset', frame=1)
    both.constraints["Follow Path"].offset = 5.0
    both.keyframe_insert('constraints["Follow Path"].offset', frame=61)
    state = _state(both, track)
    with pytest.raises(RuntimeError, match="whole path animation"):
        bpy.ops.keyanim.retime_by_arclength(object=both.name, use_frame_range=True, frame_start=10, frame_end=50)
    assert _state(both, track) == state


def test_follow_path_switch_keeps_inert_offset_factor_keys(clean_scene, keyanim) -> None:
    """A rider retimed with Fixed Position, then switched off and put on a curve with keyed Evaluation Time: the
    retime moves the path animation onto the offset factor (not the stale backup), restore gives the old keys back."""
    track, rider = _follow_path_rig()
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    con = rider.constraints["Follow Path"]
    con.use_fixed_location = False
    track.data.eval_time = 0.0
    track.data.keyframe_insert("eval_time", frame=1)
    track.data.eval_time = 100.0
    track.data.keyframe_insert("eval_time", frame=61)
    original = _state(rider, track)
    before, _ = _rider_speed(rider, 1, 61)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    once = _state(rider, track)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == once
    after, _ = _rider_speed(rider, 1, 61)
    print(f"Follow Path over inert offset-factor keys: speed dev {before:.2%} -> {after:.3%}")
    assert before > 0.3 and after <= 0.005
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original


def test_partial_range_inside_one_segment(clean_scene, keyanim) -> None:
    """Both ends of the range inside one Bézier segment (keys at 1 and 61 only, retime 10..50): outside unchanged."""
    obj = _keyed(keyset=[(1, (0.0, 0.0, 0.0)), (61, (4.0, 3.0, 1.0))])
    keys = module("keyanim_addon.blender.keys")
    outside = np.concatenate([np.linspace(1, 10, 91), np.linspace(50, 61, 111)])
    before = np.stack([keys.evaluate(fc, outside) for fc in _fcurves(obj)], axis=1)
    assert bpy.ops.keyanim.retime_by_arclength(object=obj.name, use_frame_range=True, frame_start=10,
                                               frame_end=50) == {"FINISHED"}
    after = np.stack([keys.evaluate(fc, outside) for fc in _fcurves(obj)], axis=1)
    print(f"one segment, frames 10-50: outside moved {np.max(np.abs(after - before)):.1e}")
    assert np.max(np.abs(after - before)) <= 1e-5


def _cyclic_track() -> bpy.types.Object:
    track = _track("Loop")
    track.data.splines[0].use_cyclic_u = True
    return track


def _driven_state(rider, track) -> dict:
    """_state plus the drivers and the influence (the retime must leave both alone)."""
    out = _state(rider, track)
    for owner in (rider, track.data):
        anim = owner.animation_data
        out[owner.name + " drivers"] = [] if anim is None else [
            (d.data_path, d.driver.expression, d.mute) for d in anim.drivers]
    out["influence"] = rider.constraints["Follow Path"].influence
    out["location"] = tuple(rider.location)
    return out


def test_follow_path_cyclic_curve_wraps(clean_scene, keyanim) -> None:
    """A cyclic curve, Evaluation Time keyed 0 → 250 over frames 1-101 (2.5 laps, auto-clamped keys): retimed to EASE
    12/8, the offset factor runs past 1 (Blender evaluates it unclamped and wraps it) and the world speed follows the
    profile across the seams; restore gives everything back.
    The same keys on the open curve (past its ends) are refused, nothing changed."""
    track = _cyclic_track()
    rider = _rider(track)
    for frame, value in ((1, 0.0), (101, 250.0)):
        track.data.eval_time = value
        track.data.keyframe_insert("eval_time", frame=frame)
    original = _state(rider, track)
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    profile = lambda f: kinegraph.ease_duration_profile(f - 1, 12, 8, 100)
    before, _ = _rider_profile(rider, 1, 101, profile)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name, speed="EASE", ease_in_frames=12,
                                               ease_out_frames=8) == {"FINISHED"}
    fc = _factor_fcurve(rider)
    top = max(k.co[1] for k in fc.keyframe_points)
    after, pos = _rider_profile(rider, 1, 101, profile)
    track_pts = _track_samples(rider)
    diag = float(np.linalg.norm(np.ptp(track_pts, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track_pts))) / diag
    print(f"Follow Path cyclic, 2.5 laps, EASE 12/8: speed dev from the profile {before:.2%} -> {after:.3%} of peak, "
          f"{len(fc.keyframe_points)} keys, "
          f"factor up to {top:.4g}, path {dist:.1e}")
    assert before > 0.1 and after <= 0.005 and dist <= 1e-4 and abs(top - 2.5) < 1e-6 and len(fc.keyframe_points) > 2
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original
    track.data.splines[0].use_cyclic_u = False
    state = _state(rider, track)
    with pytest.raises(RuntimeError, match="past the ends"):
        bpy.ops.keyanim.retime_by_arclength(object=rider.name)
    assert _state(rider, track) == state


def test_follow_path_driver_on_eval_time(clean_scene, keyanim, request) -> None:
    """Evaluation Time driven by frame²/40 (a simple expression, no Python): evaluated per frame as Blender does, the
    rider retimed to constant speed over the scene frames it is on the curve; driver untouched; restore exact.
    An invalid driver (unknown name) is refused, nothing changed."""
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 61
    request.addfinalizer(lambda: setattr(scene, "frame_end", 250))     # the default, which later tests assume
    track = _track()
    rider = _rider(track)
    drv = track.data.driver_add("eval_time")
    drv.driver.type = "SCRIPTED"
    drv.driver.expression = "frame * frame / 40"
    original = _driven_state(rider, track)
    before, _ = _rider_speed(rider, 1, 61)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    assert "driver" in scene.keyanim.last_report
    assert rider.constraints["Follow Path"].use_fixed_location
    recipe = rider["keyanim_retime"]
    after, pos = _rider_speed(rider, recipe["frame_start"], recipe["frame_end"])
    track_pts = _track_samples(rider)
    diag = float(np.linalg.norm(np.ptp(track_pts, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track_pts))) / diag
    n = len(_factor_fcurve(rider).keyframe_points)
    print(f"Follow Path driven eval_time: frames {recipe['frame_start']:g}-{recipe['frame_end']:g}, speed dev "
          f"{before:.2%} -> {after:.3%}, {n} keys, path {dist:.1e}")
    assert before > 0.3 and after <= 0.005 and dist <= 1e-4
    # The driver reaches the curve's end (eval 100) at frame sqrt(4000) = 63.2 > 61: the range is the scene's.
    assert abs(recipe["frame_start"] - 1) < 1e-6 and abs(recipe["frame_end"] - 61) < 1e-6
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _driven_state(rider, track) == original
    drv.driver.expression = "no_such_name * 2"
    broken = _rider(track, "Broken")
    state = _driven_state(broken, track)
    with pytest.raises(RuntimeError, match="driver .* is invalid"):
        bpy.ops.keyanim.retime_by_arclength(object=broken.name)
    assert _driven_state(broken, track) == state


def test_follow_path_influence_blend(clean_scene, keyanim) -> None:
    """Influence 0.4, own location (1, 2, 3): the world position is the blend; the retime measures it and keeps the
    blend (constant world speed, influence and location untouched); keyed influence and keyed location refused."""
    track, rider = _follow_path_rig()
    con = rider.constraints["Follow Path"]
    rider.location = (1.0, 2.0, 3.0)
    con.influence = 0.4
    original = _driven_state(rider, track)
    before, _ = _rider_speed(rider, 1, 61)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name) == {"FINISHED"}
    after, pos = _rider_speed(rider, 1, 61)
    factors = _factor_fcurve(rider).evaluate
    u = np.array([factors(f) for f in np.arange(1 * SUB, 61 * SUB + 1, 40) / SUB])
    con.influence = 1.0
    full = _track_samples(rider)
    ends = np.array([np.interp(x, np.linspace(0, 1, len(full)), full[:, k]) for x in u for k in range(3)]).reshape(-1, 3)
    con.influence = 0.4
    blend = float(np.max(np.abs(pos[::40] - (0.6 * np.array([1.0, 2.0, 3.0]) + 0.4 * ends))))
    print(f"Follow Path influence 0.4: speed dev {before:.2%} -> {after:.3%}, |world - blend| {blend:.1e}")
    assert before > 0.3 and after <= 0.005 and blend <= 2e-3
    assert con.influence == pytest.approx(0.4) and tuple(rider.location) == (1.0, 2.0, 3.0)
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _driven_state(rider, track) == original
    rider.keyframe_insert('constraints["Follow Path"].influence', frame=1)
    state = _driven_state(rider, track)
    with pytest.raises(RuntimeError, match="influence is animated"):
        bpy.ops.keyanim.retime_by_arclength(object=rider.name)
    assert _driven_state(rider, track) == state
    module("keyanim_addon.blender.compat").remove_fcurve(
        rider, _fcurve_of(rider, 'constraints["Follow Path"].influence'))
    rider.keyframe_insert("location", frame=1)
    rider.location = (2.0, 2.0, 3.0)
    rider.keyframe_insert("location", frame=61)
    state = _driven_state(rider, track)
    with pytest.raises(RuntimeError, match="blends"):
        bpy.ops.keyanim.retime_by_arclength(object=rider.name)
    assert _driven_state(rider, track) == state


def _fcurve_of(obj, path):
    return module("keyanim_addon.blender.compat").find_fcurve(obj, path, 0)


def _eval_state(track) -> dict:
    """The curve's Evaluation Time animation, its modifiers' mute flags included."""
    compat = module("keyanim_addon.blender.compat")
    fc = compat.find_fcurve(track.data, "eval_time", 0)
    return {"value": track.data.eval_time, "anim": track.data.animation_data is not None,
            "action": track.data.animation_data is not None and track.data.animation_data.action is not None,
            "fcurve": None if fc is None else (module("keyanim_addon.blender.keys").read_keys(fc).to_dict(),
                                               fc.mute, [(m.type, m.mute) for m in fc.modifiers]),
            "props": sorted(track.data.keys())}


def test_follow_path_retime_on_curve_eval_time(clean_scene, keyanim) -> None:
    """follow_target CURVE on Animate Path (Generator, shared by two riders): keys on Evaluation Time, the Generator
    muted, the rider eases 12/8 within 0.5 % of the profile, Fixed Position stays off, the other rider moves with it;
    re-apply gives the same keys; restore gives the curve, both riders and their motion back exactly."""
    track = _track()
    rider = _rider(track)
    other = _rider(track, "Other", offset=20.0)
    eval_fc = _animate_path(rider)
    f0, f1 = _generator_frames(track, eval_fc)
    original, curve_before = (_state(rider, track), _state(other, track)), _eval_state(track)
    t_other = np.arange(1 * SUB, 150 * SUB + 1, 3) / SUB
    other_before = _world(other, t_other)
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    profile = lambda f: kinegraph.ease_duration_profile(f - f0, 12, 8, f1 - f0)
    before, _ = _rider_profile(rider, f0, f1, profile)
    options = {"object": rider.name, "speed": "EASE", "ease_in_frames": 12, "ease_out_frames": 8,
               "follow_target": "CURVE"}
    assert bpy.ops.keyanim.retime_by_arclength(**options) == {"FINISHED"}
    report = bpy.context.scene.keyanim.last_report
    assert "Evaluation Time" in report and "1 other rider" in report
    assert not rider.constraints["Follow Path"].use_fixed_location and _factor_fcurve(rider) is None
    assert len(eval_fc.keyframe_points) >= 2 and all(m.mute for m in eval_fc.modifiers)
    after, pos = _rider_profile(rider, f0, f1, profile)
    track_pts = _track_samples(rider)
    diag = float(np.linalg.norm(np.ptp(track_pts, axis=0)))
    dist = float(np.max(_distance_to(pos[::5], track_pts))) / diag
    moved = float(np.max(np.abs(_world(other, t_other) - other_before)))
    once = [tuple(k.co) for k in eval_fc.keyframe_points]
    assert bpy.ops.keyanim.retime_by_arclength(**options) == {"FINISHED"}
    again = float(np.max(np.abs(np.array(once) - np.array([tuple(k.co) for k in eval_fc.keyframe_points]))))
    print(f"Follow Path on Evaluation Time, EASE 12/8: speed dev from the profile {before:.2%} -> {after:.3%} of "
          f"peak, {len(once)} keys, path {dist:.1e}, other rider moved {moved:.2g}, re-apply changed keys {again:.1e}")
    assert before > 0.1 and after <= 0.005 and dist <= 1e-4 and moved > 0.1 and again <= 1e-4
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert (_state(rider, track), _state(other, track)) == original and _eval_state(track) == curve_before
    assert np.max(np.abs(_world(other, t_other) - other_before)) == 0


def test_follow_path_retime_on_curve_refused(clean_scene, keyanim) -> None:
    """follow_target CURVE refused, nothing changed: Fixed Position on, a keyed Offset, a driven Evaluation Time."""
    track, fixed = _follow_path_rig()
    state = (_driven_state(fixed, track), _eval_state(track))
    with pytest.raises(RuntimeError, match="Fixed Position"):
        bpy.ops.keyanim.retime_by_arclength(object=fixed.name, follow_target="CURVE")
    assert (_driven_state(fixed, track), _eval_state(track)) == state
    rider = _rider(track, "Keyed Offset")
    rcon = rider.constraints["Follow Path"]
    for frame, value in ((1, 0.0), (61, -100.0)):
        rcon.offset = value
        rider.keyframe_insert('constraints["Follow Path"].offset', frame=frame)
    state = (_driven_state(rider, track), _eval_state(track))
    with pytest.raises(RuntimeError, match="Offset is animated"):
        bpy.ops.keyanim.retime_by_arclength(object=rider.name, follow_target="CURVE")
    assert (_driven_state(rider, track), _eval_state(track)) == state
    loose = _rider(track, "Driven")
    drv = track.data.driver_add("eval_time")
    drv.driver.type = "SCRIPTED"
    drv.driver.expression = "frame"
    state = (_driven_state(loose, track), _eval_state(track))
    with pytest.raises(RuntimeError, match="driven"):
        bpy.ops.keyanim.retime_by_arclength(object=loose.name, follow_target="CURVE")
    assert (_driven_state(loose, track), _eval_state(track)) == state


def test_follow_path_cyclic_animate_path_and_driven_offset(clean_scene, keyanim, request) -> None:
    """A cyclic curve under Animate Path (path duration 40, scene 1-121: 3 laps) is retimed over the whole scene, not
    clamped to one lap; a rider whose Offset is driven (-frame²/120) is evaluated through the driver. Both within
    0.5 % (EASE 12/8 of the profile, CONSTANT), restore exact."""
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 121
    request.addfinalizer(lambda: setattr(scene, "frame_end", 250))
    track = _cyclic_track()
    track.data.path_duration = 40
    rider = _rider(track)
    _animate_path(rider)
    original = _state(rider, track)
    kinegraph = module("keyanim_addon.core.kinegraph.graphs")
    profile = lambda f: kinegraph.ease_duration_profile(f - 1, 12, 8, 120)
    assert bpy.ops.keyanim.retime_by_arclength(object=rider.name, speed="EASE", ease_in_frames=12,
                                               ease_out_frames=8) == {"FINISHED"}
    recipe = rider["keyanim_retime"]
    top = max(k.co[1] for k in _factor_fcurve(rider).keyframe_points)
    after, _ = _rider_profile(rider, 1, 121, profile)
    print(f"Follow Path cyclic Animate Path: frames {recipe['frame_start']:g}-{recipe['frame_end']:g}, factor up to "
          f"{top:.4g}, EASE 12/8 speed dev {after:.3%} of peak")
    assert recipe["frame_start"] == 1 and recipe["frame_end"] == 121 and abs(top - 3.0) < 1e-4 and after <= 0.005
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    assert _state(rider, track) == original
    plain = _track("Plain")
    driven = _rider(plain, "Driven Offset")
    drv = driven.driver_add('constraints["Follow Path"].offset')
    drv.driver.type = "SCRIPTED"
    drv.driver.expression = "-frame * frame / 150"
    original = _driven_state(driven, plain)
    before, _ = _rider_speed(driven, 1, 121)
    assert bpy.ops.keyanim.retime_by_arclength(object=driven.name) == {"FINISHED"}
    recipe = driven["keyanim_retime"]
    after, _ = _rider_speed(driven, recipe["frame_start"], recipe["frame_end"])
    print(f"Follow Path driven offset: frames {recipe['frame_start']:g}-{recipe['frame_end']:g}, speed dev "
          f"{before:.2%} -> {after:.3%}")
    # -offset/100 reaches 1 at frame sqrt(15000) = 122.5 > 121: the range is the scene's.
    assert after <= 0.005 and before > 0.3 and recipe["frame_end"] == 121
    assert bpy.ops.keyanim.path_restore(object=driven.name) == {"FINISHED"}
    assert _driven_state(driven, plain) == original


def test_path_panel_offers_the_curve_retime_for_a_rider(clean_scene, keyanim) -> None:
    """The Path panel draws 'Retime on Curve (All Riders)' (follow_target CURVE, the panel's settings) only for a
    Follow Path rider without Fixed Position, and running that button's settings does what it says."""
    ui_path = module("keyanim_addon.ui.path")
    track = _track()
    rider = _rider(track)
    for frame, value in ((1, 0.0), (61, 100.0)):
        track.data.eval_time = value
        track.data.keyframe_insert("eval_time", frame=frame)
    bpy.context.view_layer.objects.active = rider
    bpy.context.scene.keyanim.path.speed = "EASE"
    layout = Layout()
    ui_path.KEYANIM_PT_path.draw(types.SimpleNamespace(layout=layout), bpy.context)
    curve_buttons = [b for b in layout.buttons() if b.text == "Retime on Curve (All Riders)"]
    assert len(curve_buttons) == 1
    settings = curve_buttons[0].props
    assert settings["follow_target"] == "CURVE" and settings["object"] == rider.name and settings["speed"] == "EASE"
    assert bpy.ops.keyanim.retime_by_arclength(**settings) == {"FINISHED"}
    assert not rider.constraints["Follow Path"].use_fixed_location and _factor_fcurve(rider) is None
    assert bpy.ops.keyanim.path_restore(object=rider.name) == {"FINISHED"}
    rider.constraints["Follow Path"].use_fixed_location = True
    layout = Layout()
    ui_path.KEYANIM_PT_path.draw(types.SimpleNamespace(layout=layout), bpy.context)
    assert not [b for b in layout.buttons() if b.text == "Retime on Curve (All Riders)"]
    assert layout.buttons("keyanim.retime_by_arclength")
