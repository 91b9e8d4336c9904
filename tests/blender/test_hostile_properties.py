"""Property-based hostile input (issue 21): hypothesis generates scenes (objects of every type, keys with NaN, inf,
huge and negative values, empty and single-key curves, linked and overridden data from a library file, shared
actions, NLA, locked and modified F-curves) and arguments for every bpy.ops.keyanim operator, and checks that each
call either refuses with a clear message and leaves every datablock as it was (guard.fingerprint), or succeeds
with finite keys and transforms and every linked datablock as it was. Bounded: a fixed number of examples per
test, no deadline."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .conftest import module, share_action

FLT_MAX = 3.4028234663852886e38
NASTY_FLOATS = [math.nan, math.inf, -math.inf, FLT_MAX, -FLT_MAX, 1e30, -1e30, -1.0, 0.0, 1e-30]
NASTY_INTS = [-1_000_000_000, -1, 0, 1, 2, 1_000_000_000]
SKIPPED = {"kinegraph_preview", "rotation_speed_plot", "path_speed_graph", "colour_strip", "export_morph_rig"}
"""UI-only operators (previews and plots drawn in the window) and the one that writes a file the user names."""
KINDS = ["MESH", "EMPTY", "CAMERA", "CURVE", "ARMATURE", "LIGHT"]
PATHS = ["location", "rotation_euler", "scale", "nope", ""]
KEY_VALUES = st.one_of(st.floats(-10, 10), st.sampled_from([math.nan, math.inf, -math.inf, FLT_MAX, 1e30, -1e30]))
KEYS = st.lists(st.tuples(st.integers(-5, 60), KEY_VALUES), min_size=0, max_size=5)
SETTINGS = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


def _operators() -> list[str]:
    return sorted(n for n in dir(bpy.ops.keyanim) if not n.startswith("_") and n not in SKIPPED)


def _clear() -> None:
    """An empty file: every object, mesh, action, group, image ... and library removed, the frame range reset."""
    for lib in list(bpy.data.libraries):
        bpy.data.libraries.remove(lib)
    for name in ("objects", "meshes", "actions", "node_groups", "curves", "armatures", "images", "lattices",
                 "cameras", "lights", "collections"):
        collection = getattr(bpy.data, name)
        for item in list(collection):
            collection.remove(item)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 250
    scene.frame_set(1)


def _data(kind: str, name: str):
    if kind == "MESH":
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], [],
                         [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        return mesh
    if kind == "CAMERA":
        return bpy.data.cameras.new(name)
    if kind == "CURVE":
        curve = bpy.data.curves.new(name, "CURVE")
        spline = curve.splines.new("BEZIER")
        spline.bezier_points.add(1)
        spline.bezier_points[1].co = (2.0, 1.0, 0.0)
        return curve
    if kind == "ARMATURE":
        return bpy.data.armatures.new(name)
    if kind == "LIGHT":
        return bpy.data.lights.new(name, "POINT")
    return None


def _key(obj: bpy.types.Object, path: str, index: int, keys: list) -> None:
    """Key obj.path[index] at the given (frame, value)s, values written raw (NaN and inf kept)."""
    if not keys:
        return
    for frame, _ in keys:
        obj.keyframe_insert(path, index=index, frame=frame)
    compat = module("keyanim_addon.blender.compat")
    fcurve = compat.find_fcurve(obj, path, index)
    for point, (_, value) in zip(sorted(fcurve.keyframe_points, key=lambda p: p.co.x), sorted(keys)):
        point.co.y = point.handle_left.y = point.handle_right.y = value


@st.composite
def scenes(draw) -> dict:
    """A recipe for a scene around the object 'Subject' (and maybe 'Twin')."""
    return {
        "kind": draw(st.sampled_from(KINDS)),
        "location": [draw(KEYS) for _ in range(3)],
        "rotation": draw(KEYS),
        "twin": draw(st.sampled_from(["none", "plain", "shared action"])),
        "nla": draw(st.booleans()),
        "lock": draw(st.booleans()),
        "modifier": draw(st.booleans()),
        "linked": draw(st.sampled_from(["local", "local", "linked", "override"])),
    }


def _build(recipe: dict, library: str) -> None:
    """Make the scene a recipe describes (linked or overridden 'Subject' loaded from `library`)."""
    if recipe["linked"] != "local":
        with bpy.data.libraries.load(library, link=True) as (_src, dst):
            dst.objects = ["Subject"]
        obj = dst.objects[0]
        bpy.context.scene.collection.objects.link(obj)
        if recipe["linked"] == "override":
            obj = obj.override_create(remap_local_usages=True)
    else:
        obj = bpy.data.objects.new("Subject", _data(recipe["kind"], "Subject"))
        bpy.context.scene.collection.objects.link(obj)
        for i, keys in enumerate(recipe["location"]):
            _key(obj, "location", i, keys)
        _key(obj, "rotation_euler", 2, recipe["rotation"])
        curves = list(module("keyanim_addon.blender.compat").fcurves(obj))
        if curves and recipe["lock"]:
            curves[0].lock = True
        if curves and recipe["modifier"]:
            curves[-1].modifiers.new("CYCLES")
        if curves and recipe["nla"]:
            action = obj.animation_data.action
            obj.animation_data.nla_tracks.new().strips.new("strip", 1, action)
    if recipe["twin"] != "none":
        twin = bpy.data.objects.new("Twin", _data("MESH", "Twin"))
        bpy.context.scene.collection.objects.link(twin)
        twin.location = (3.0, 0.0, 0.0)
        anim = obj.animation_data
        if recipe["twin"] == "shared action" and anim is not None and anim.action is not None:
            share_action(twin, obj)
    bpy.context.view_layer.objects.active = obj
    for o in bpy.context.view_layer.objects:
        o.select_set(o.name in ("Subject", "Twin"))


def _value(draw, prop: bpy.types.Property):
    """A hostile but plausible value for one operator property."""
    if prop.type == "FLOAT":
        pool = st.one_of(st.sampled_from(NASTY_FLOATS), st.floats(-5, 5))
        return [draw(pool) for _ in range(prop.array_length)] if prop.is_array else draw(pool)
    if prop.type == "INT":
        return draw(st.one_of(st.sampled_from(NASTY_INTS), st.integers(-3, 40)))
    if prop.type == "BOOLEAN":
        return draw(st.booleans())
    if prop.type == "ENUM":
        return draw(st.sampled_from([item.identifier for item in prop.enum_items]))
    if prop.type == "STRING":
        if prop.identifier in ("object", "armature", "target", "origin", "attractor", "rig", "cage"):
            return draw(st.sampled_from(["Subject", "Twin", "", "Missing"]))
        if prop.identifier in ("data_path", "factor_path", "source_path"):
            return draw(st.sampled_from(PATHS))
        return draw(st.sampled_from(["", "nope", "0,nan; 1,inf"]))
    if prop.type == "COLLECTION" and prop.identifier == "objects":
        return draw(st.sampled_from([[], [{"name": "Twin"}], [{"name": "Missing"}]]))
    return None


@st.composite
def calls(draw, first_half: bool) -> tuple[str, dict]:
    """An operator (of the first or second half of the sorted list, looked up once the extension is enabled) and
    one to three of its properties set to hostile values (the target mostly 'Subject')."""
    name = draw(st.sampled_from(_half(first_half)))
    rna = getattr(bpy.ops.keyanim, name).get_rna_type().properties
    props = [p for p in rna if p.identifier != "rna_type" and not (p.type == "COLLECTION" and p.identifier != "objects")]
    chosen = draw(st.lists(st.sampled_from(props), min_size=1, max_size=3, unique_by=lambda p: p.identifier)) \
        if props else []
    args = {}
    if "object" in rna.keys():
        args["object"] = "Subject"
    for prop in chosen:
        value = _value(draw, prop)
        if value is not None:
            args[prop.identifier] = value
    return name, args


def _finite_results() -> list[str]:
    """What is not finite after a successful call: keys of any action, any object's evaluated world matrix."""
    bad = []
    scene = bpy.context.scene
    for frame in (scene.frame_start, 7, 23):
        scene.frame_set(frame)
        for obj in scene.objects:
            m = np.array(obj.matrix_world)
            if not np.isfinite(m).all() or (np.abs(m) >= FLT_MAX).any():
                bad.append(f"{obj.name} matrix at frame {frame}")
    for action in bpy.data.actions:
        if action.library is not None:
            continue
        for user in module("keyanim_addon.blender.guard").action_users(action)[:1]:
            for fcurve in module("keyanim_addon.blender.compat").fcurves(user):
                for point in fcurve.keyframe_points:
                    if not all(math.isfinite(v) and abs(v) < FLT_MAX for v in (*point.co, *point.handle_left,
                                                                               *point.handle_right)):
                        bad.append(f"{action.name} {fcurve.data_path}[{fcurve.array_index}]")
                        break
    return bad


def _source_bad(recipe: dict) -> bool:
    """Whether the generated scene itself holds non-finite keys (then a success may keep them as they were)."""
    return any(not (math.isfinite(v) and abs(v) < FLT_MAX) for keys in (*recipe["location"], recipe["rotation"])
               for _, v in keys)


@pytest.fixture(scope="module")
def library(keyanim, tmp_path_factory) -> str:
    """A library .blend with a keyed mesh 'Subject' (its action and mesh), for linked and overridden scenes."""
    _clear()
    obj = bpy.data.objects.new("Subject", _data("MESH", "Subject"))
    bpy.context.scene.collection.objects.link(obj)
    for frame, x in ((1, 0.0), (10, 2.0), (20, 1.0), (30, 4.0)):
        obj.location = (x, x * 0.5, 0.2 * x)
        obj.rotation_euler = (0.1 * x, 0.0, 0.3 * x)
        obj.keyframe_insert("location", frame=frame)
        obj.keyframe_insert("rotation_euler", frame=frame)
    path = str(tmp_path_factory.mktemp("hostile") / "library.blend")
    bpy.data.libraries.write(path, {obj}, fake_user=True)
    _clear()
    yield path
    _clear()


def _check(recipe: dict, name: str, args: dict, library: str) -> None:
    _clear()
    _build(recipe, library)
    scene = bpy.context.scene
    scene.frame_set(scene.frame_current)
    guard = module("keyanim_addon.blender.guard")
    before = guard.fingerprint()
    try:
        result = getattr(bpy.ops.keyanim, name)(**args)
    except (TypeError, ValueError, OverflowError):
        result = None                       # refused by Blender's property checks, before the operator ran
    except RuntimeError as exc:
        text = str(exc)
        assert "Traceback" not in text, f"{name}({args}) on {recipe}: {text}"
        result = {"CANCELLED"}
    if result is None or "CANCELLED" in result:
        scene.frame_set(scene.frame_current)
        assert guard.fingerprint() == before, f"{name}({args}) on {recipe} cancelled but changed the file"
        return
    after = guard.fingerprint()
    changed = [key for key, entry in before.items() if not key.endswith("/") and after.get(key) != entry]
    assert not changed, f"{name}({args}) on {recipe} changed linked data {changed}"
    if not _source_bad(recipe):
        bad = _finite_results()
        assert not bad, f"{name}({args}) on {recipe} succeeded with non-finite results: {bad}"


def _half(first: bool) -> list[str]:
    names = _operators()
    return names[: len(names) // 2] if first else names[len(names) // 2:]


@SETTINGS
@given(recipe=scenes(), call=calls(True))
def test_first_half_of_the_operators(library, recipe, call) -> None:
    _check(recipe, *call, library)


@SETTINGS
@given(recipe=scenes(), call=calls(False))
def test_second_half_of_the_operators(library, recipe, call) -> None:
    _check(recipe, *call, library)
