"""The course's two animated deformations (section 12): the spoon and the kettle.

Spoon: a KeyAnim Bend curls the bowl about the v axis, Θ = Θ0 f_Θw(w) f_Θt(t): the spatial factor
curve is the bend's Profile, the temporal one the keyed Factor (ease in and out, there and back).
Kettle: a KeyAnim Taper widens the belly, s = 1 + s0 f_sw(w) f_st(t), and a linear lattice with one
shape key moves it down, z = z0 f_zw(w) f_zt(t); z0 is chosen from two measured volumes so that the
volume stays nearly constant, and the volume change over the animation is printed.
"""

from __future__ import annotations

import math
from importlib import import_module

import bpy
import numpy as np
from mathutils import Vector

SPOON_PROFILE = "0,0; 0.35,0.15; 0.75,0.8; 1,1"
BELLY_PROFILE = "0,0.35; 0.22,1; 0.45,0; 1,0"
BELLY_TOP = 0.45  # w0: the deformation acts below it
LATTICE_LEVELS = 21  # w steps of 0.05: BELLY_TOP is a level, so the lattice's linear f_zw is exact


def _mesh(name: str, verts: np.ndarray, faces: list) -> bpy.types.Mesh:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], faces)
    mesh.validate()
    return mesh


def loft(sections: np.ndarray) -> tuple[np.ndarray, list]:
    """A closed surface through rings of points (rows x around x 3), capped at both ends by a centre point."""
    rows, around, _ = sections.shape
    verts = np.concatenate([sections.reshape(-1, 3), sections[0].mean(axis=0, keepdims=True),
                            sections[-1].mean(axis=0, keepdims=True)])
    first, last = rows * around, rows * around + 1
    faces = []
    for r in range(rows - 1):
        for a in range(around):
            b = (a + 1) % around
            faces.append((r * around + a, r * around + b, (r + 1) * around + b, (r + 1) * around + a))
    for a in range(around):
        b = (a + 1) % around
        faces.append((first, b, a))
        faces.append((last, (rows - 1) * around + a, (rows - 1) * around + b))
    tris = np.array([(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)])
    if np.einsum("ij,ij->i", verts[tris[:, 0]], np.cross(verts[tris[:, 1]], verts[tris[:, 2]])).sum() < 0:
        faces = [tuple(reversed(f)) for f in faces]  # outward normals: positive volume
    return verts, faces


def spoon_mesh() -> bpy.types.Mesh:
    """A spoon standing along +z (the bowl on top, its hollow toward -y): handle, neck and bowl, closed."""
    y = np.linspace(-2.2, 1.95, 120)
    phi = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
    bowl = np.sqrt(np.clip(1 - ((y - 1.3) / 0.65) ** 2, 0.0, 1.0))
    width = np.maximum(0.09 + 0.03 * (y + 2.2) / 3.0, 0.48 * bowl)
    thick = np.maximum(0.035, 0.14 * bowl)
    dish = -0.08 * bowl
    x = width[:, None] * np.cos(phi)[None]
    z = thick[:, None] * np.sin(phi)[None] + dish[:, None] + 0.1 * (x / 0.48) ** 2 * bowl[:, None]
    sections = np.stack([x, z, np.broadcast_to(y[:, None], x.shape)], axis=-1)
    return _mesh("Spoon", *loft(sections))


def kettle_mesh() -> bpy.types.Mesh:
    """A kettle on z = 0..1.9: a lathed body with a knob, a spout and a handle (closed parts)."""
    t = np.linspace(0.0, 1.0, 60)
    z = 1.9 * t
    radius = (0.02 + 0.98 * np.sin(np.pi * np.clip(t / 0.72, 0, 1)) ** 0.55 * (t < 0.72)
              + (0.55 - 0.5 * np.clip((t - 0.72) / 0.28, 0, 1) ** 0.6) * (t >= 0.72) * (t < 0.985) + 0.02 * (t >= 0.985))
    radius = np.maximum(radius, 0.02)
    phi = np.linspace(0.0, 2 * math.pi, 40, endpoint=False)
    body = np.stack([radius[:, None] * np.cos(phi), radius[:, None] * np.sin(phi),
                     np.broadcast_to(z[:, None], (len(z), len(phi)))], axis=-1)
    parts = [loft(body)]
    s = np.linspace(0.0, 1.0, 16)
    spout_path = np.column_stack([0.75 + 0.75 * s, np.zeros_like(s), 0.75 + 0.55 * s + 0.25 * s ** 2])
    parts.append(loft(_tube(spout_path, 0.16 - 0.09 * s)))
    a = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 24)
    handle_path = np.column_stack([-0.72 - 0.45 * np.cos(a), np.zeros_like(a), 1.02 + 0.4 * np.sin(a)])
    parts.append(loft(_tube(handle_path, np.full_like(a, 0.065))))
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.extend(tuple(i + offset for i in face) for face in f)
        offset += len(v)
    return _mesh("Kettle", np.concatenate(verts), faces)


def _tube(path: np.ndarray, radius: np.ndarray, around: int = 16) -> np.ndarray:
    """Rings of `radius` around a polyline (rows x around x 3), perpendicular to it."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(tangent, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    up = np.cross(side, tangent)
    phi = np.linspace(0.0, 2 * math.pi, around, endpoint=False)
    ring = np.cos(phi)[None, :, None] * side[:, None] + np.sin(phi)[None, :, None] * up[:, None]
    return path[:, None] + radius[:, None, None] * ring


def key_there_and_back(demo, obj: bpy.types.Object, data_path: str, frames: tuple[int, int, int]) -> None:
    """Key a factor 0 → 1 → 0 and time it with the course's sine ease-in/ease-out kinegraph: f_t(t)."""
    demo.api.write_hermite_keys(obj, data_path, 0, frames, (0.0, 1.0, 0.0), (0.0, 0.0, 0.0))
    demo.api.apply_kinegraph(obj.name, data_path, "EASE_IN_OUT", index=0, shape="SINE")


def keyanim_module(demo, name: str):
    """A module of the loaded KeyAnim extension, e.g. "core.deform.barr" (the package the API lives in)."""
    return import_module(demo.api.__name__.rsplit(".", 1)[0] + "." + name)


def volume(demo, obj: bpy.types.Object) -> float:
    """Volume of the evaluated (deformed) mesh, by core.barr.signed_volume."""
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    mesh.calc_loop_triangles()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    ev.to_mesh_clear()
    return keyanim_module(demo, "core.deform.barr").signed_volume(co.reshape(-1, 3), tris.reshape(-1, 3))


def build_spoon(demo, collection, origin) -> bpy.types.Object:
    spoon = bpy.data.objects.new("Spoon", spoon_mesh())
    collection.objects.link(spoon)
    spoon.location = origin
    lower, upper, theta0 = 0.35, 1.0, math.radians(75.0)
    mod = demo.api.add_deformer(spoon, "BEND", axis="Z", fit_bounds=False, lower=lower, upper=upper, center=lower,
                                curvature=theta0 / (upper - lower), profile=SPOON_PROFILE)
    key_there_and_back(demo, spoon, demo.api.deformer_input_path(mod, "Factor"), (1, demo.frame_end // 2,
                                                                                 demo.frame_end))
    demo.note(f"barr spoon: KeyAnim Bend along z toward x (rotation about the v = y axis), Θ0 = 75°, f_Θw = Profile {SPOON_PROFILE!r}, f_Θt keyed 0→1→0 with a sine ease kinegraph")
    return spoon


def squash_lattice(collection, kettle: bpy.types.Object) -> bpy.types.Object:
    """A linear lattice around the kettle (w = 0..1 over its height) with a shape key "Squash"."""
    lo = np.min([c[:] for c in kettle.bound_box], axis=0)
    hi = np.max([c[:] for c in kettle.bound_box], axis=0)
    lattice = bpy.data.lattices.new("Kettle Squash")
    lattice.points_u, lattice.points_v, lattice.points_w = 2, 2, LATTICE_LEVELS
    lattice.interpolation_type_u = lattice.interpolation_type_v = lattice.interpolation_type_w = "KEY_LINEAR"
    obj = bpy.data.objects.new("Kettle Squash", lattice)
    collection.objects.link(obj)
    size = hi - lo
    obj.location = kettle.matrix_world @ Vector((lo + hi) / 2)
    obj.scale = (size[0] * 1.8, size[1] * 1.8, size[2])
    obj.shape_key_add(name="Basis")
    obj.shape_key_add(name="Squash")
    mod = kettle.modifiers.new("Kettle Squash", "LATTICE")
    mod.object = obj
    obj.hide_render = True
    return obj


def set_squash(lattice_obj: bpy.types.Object, z0: float) -> None:
    """Shape key Squash: each lattice level w moves by z0 f_zw(w), f_zw = min(w / w0, 1) (linear, then held)."""
    squash = lattice_obj.data.shape_keys.key_blocks["Squash"]
    for point, key in zip(lattice_obj.data.points, squash.data):
        w = point.co[2] + 0.5
        key.co = (point.co[0], point.co[1], point.co[2] + z0 * min(w / BELLY_TOP, 1.0) / lattice_obj.scale.z)
    lattice_obj.data.update_tag()


def build_kettle(demo, collection, origin) -> bpy.types.Object:
    kettle = bpy.data.objects.new("Kettle", kettle_mesh())
    collection.objects.link(kettle)
    kettle.location = origin
    bpy.context.view_layer.update()
    s0 = 0.35
    height = kettle.dimensions.z
    mod = demo.api.add_deformer(kettle, "TAPER", fit_bounds=False, lower=0.0, upper=height, slope=s0 / height,
                                profile=BELLY_PROFILE)
    nodes_barr = keyanim_module(demo, "blender.deform.barr")
    lattice = squash_lattice(collection, kettle)
    squash = lattice.data.shape_keys.key_blocks["Squash"]
    trial = -0.1
    set_squash(lattice, trial)

    def measured(factor: float, squashed: float) -> float:
        nodes_barr.set_inputs(mod, factor=factor)
        squash.value = squashed
        return volume(demo, kettle)

    rest, widened, tried = measured(0.0, 0.0), measured(1.0, 0.0), measured(1.0, 1.0)
    z0 = trial * (widened - rest) / (widened - tried)  # the volume is linear in z0: peak volume = rest volume
    set_squash(lattice, z0)
    g_of_f = volume_keeping_squash([0.0, 0.5, 1.0], measured, rest)
    frames = (1, demo.frame_end // 2, demo.frame_end)
    factor_path = demo.api.deformer_input_path(mod, "Factor")
    key_there_and_back(demo, kettle, factor_path, frames)
    key_squash(demo, kettle, factor_path, lattice, g_of_f)
    changes = []
    for frame in range(frames[0], frames[2] + 1, 10):
        demo.scene.frame_set(frame)
        changes.append((frame, volume(demo, kettle) / rest - 1.0))
    demo.scene.frame_set(frames[0])
    worst = max(abs(c) for _, c in changes)
    demo.note(f"barr kettle: KeyAnim Taper s0 = {s0}, f_sw = Profile {BELLY_PROFILE!r}, f_st keyed 0→1→0 with a sine ease kinegraph; "
              f"lattice squash z0 = {z0:.4f}, f_zw = min(w / {BELLY_TOP}, 1), f_zt keyed from the measured "
              f"volumes; without the squash the peak volume would change by {widened / rest - 1:+.2%}")
    demo.note("barr kettle volume change by frame: " + ", ".join(f"{f}: {c:+.5%}" for f, c in changes)
              + f" (max |change| {worst:.2e} of the rest volume)")
    return kettle


def volume_keeping_squash(factors, measured, rest: float):
    """G(F): the squash value that keeps the volume at `rest` when the taper's Factor is F.

    The mesh volume is exactly quadratic in F (x and y scale by 1 + F c) and linear in the squash value G
    (z moves by G z0 f_zw): V = rest + a F + b F² + G W(F), with W quadratic too; three F values fix both.
    """
    f = np.asarray(factors, dtype=np.float64)
    plain = np.array([measured(x, 0.0) for x in f]) - rest
    squashed = np.array([measured(x, 1.0) for x in f]) - rest - plain
    growth = np.polyfit(f, plain, 2)
    squash = np.polyfit(f, squashed, 2)
    measured(0.0, 0.0)
    return lambda x: -np.polyval(growth, x) / np.polyval(squash, x)


def key_squash(demo, kettle: bpy.types.Object, factor_path: str, lattice: bpy.types.Object, g_of_f) -> None:
    """Key the Squash value f_zt(t) = G(f_st(t)) every 6 frames, with slopes by the chain rule."""
    fcurve = next(fc for fc in demo.api.fcurves(kettle) if fc.data_path == factor_path)
    frames = np.arange(1, demo.frame_end + 1, 6, dtype=np.float64)
    if frames[-1] != demo.frame_end:
        frames = np.append(frames, demo.frame_end)
    f = demo.api.evaluate(fcurve, frames)
    h = 0.25
    df = (demo.api.evaluate(fcurve, frames + h) - demo.api.evaluate(fcurve, frames - h)) / (2 * h)
    g = g_of_f(f)
    dg = (g_of_f(np.clip(f + 1e-4, 0, None)) - g_of_f(np.clip(f - 1e-4, 0, None))) / 2e-4 * df
    block = lattice.data.shape_keys.key_blocks["Squash"]
    block.slider_max = max(1.0, float(g.max()) * 1.5)
    demo.api.write_hermite_keys(lattice.data.shape_keys, 'key_blocks["Squash"].value', 0, frames, g, dg)


def build(demo) -> None:
    collection, origin = demo.slot("barr")
    build_spoon(demo, collection, (origin[0] - 1.5, origin[1], origin[2] + 0.7))
    build_kettle(demo, collection, (origin[0] + 1.5, origin[1], origin[2] - 1.0))
