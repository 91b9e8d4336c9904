"""KeyAnim's dynamics against Blender's own in the same run: charged particles against Blender's particle system,
colliding rigid bodies against Blender's rigid-body world, time per frame and the drift of what each conserves.

    python benchmarks/bench_dynamics.py [--particles 2000] [--frames 1000] [--bodies 100] [--triangles 100000]
                                        [--body-frames 48] [--quick] [--vertices-only]

Charged particles: N particles of random charge in a softened Coulomb cloud, one step per frame at 24 fps,
KeyAnim's core (velocity Verlet, `core.dynamics.fields.pairwise`) against Blender's Newtonian particle system with
a Charge field on its particles affecting each other (`use_self_effect`), stepped by frame_set. What each
conserves: the total momentum (any pair force conserves it; Blender's charge law and softening are not
documented, so its energy is not measured) and, for ours, the energy. Rigid bodies: B boxes dropped on a
bumpy height field of T triangles, KeyAnim's `core.dynamics.rigid_contact` (8 steps per frame; corners, edges and
faces collide, as in bake_rigid_body; --vertices-only: corners only) against Blender's
rigid-body world (the field a passive MESH shape, the boxes active BOX shapes, 8 substeps per frame), stepped by
frame_set; the largest rise of the total energy over the run (collisions only lose
it) and the deepest vertex below the surface at the frames.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

from keyanim_addon.core.dynamics import fields, rigid, rigid_contact  # noqa: E402

FPS = 24.0


def clear() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = int(FPS), 1.0


def cloud(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    return rng.normal(size=(n, 3)), np.ones(n), rng.choice([-1.0, 1.0], n)


def ours_particles(n: int, frames: int) -> tuple[float, float, float]:
    """Seconds per frame, momentum drift (relative to Σ m|v|) and energy drift of the core's charged cloud."""
    x, m, q = cloud(n)
    k, eps = 1e-3, 0.05
    force = fields.pairwise(m, q, k=k, softening=eps)
    t0 = time.perf_counter()
    _, xs, vs = fields.verlet(force, x, np.zeros((n, 3)), m, 1 / FPS, frames, every=frames, pair_work=n * n)
    dt = (time.perf_counter() - t0) / frames
    p = (m[:, None] * vs[-1]).sum(axis=0)
    drift_p = float(np.linalg.norm(p) / max((m * np.linalg.norm(vs[-1], axis=1)).sum(), 1e-300))
    energy = [0.5 * (m[:, None] * vs[i] ** 2).sum() + fields.pair_energy(xs[i], m, q, k, 0.0, eps) for i in (0, -1)]
    return dt, drift_p, abs(energy[1] / energy[0] - 1)


def blender_particles(n: int, frames: int) -> tuple[float, float]:
    """Seconds per frame and momentum drift of Blender's particle system with charged particles."""
    clear()
    x, _, _ = cloud(n)
    mesh = bpy.data.meshes.new("Cloud")
    mesh.from_pydata(x.tolist(), [], [])
    emitter = bpy.data.objects.new("Cloud", mesh)
    bpy.context.scene.collection.objects.link(emitter)
    psys = emitter.modifiers.new("Particles", "PARTICLE_SYSTEM").particle_system
    s = psys.settings
    s.count, s.frame_start, s.frame_end, s.lifetime = n, 1, 1, frames + 10
    s.emit_from, s.use_emit_random, s.normal_factor = "VERT", False, 0.0
    s.physics_type, s.mass, s.use_self_effect = "NEWTON", 1.0, True
    s.effector_weights.gravity = 0.0
    s.force_field_1.type = "CHARGE"
    s.force_field_1.strength = 1e-3
    s.timestep, s.subframes = 1 / FPS, 0
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames + 1
    scene.frame_set(1)
    t0 = time.perf_counter()
    for f in range(2, frames + 2):
        scene.frame_set(f)
    dt = (time.perf_counter() - t0) / frames
    ev = emitter.evaluated_get(bpy.context.evaluated_depsgraph_get()).particle_systems[0]
    v = np.empty(len(ev.particles) * 3)
    ev.particles.foreach_get("velocity", v)
    v = v.reshape(-1, 3)
    return dt, float(np.linalg.norm(v.sum(axis=0)) / max(np.linalg.norm(v, axis=1).sum(), 1e-300))


def height_field(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of z = 0.1·sin(x)·cos(y), 20 m across, about `triangles` triangles."""
    side = max(2, int(np.sqrt(triangles / 2)))
    g = np.linspace(-10, 10, side + 1)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    v = np.stack([xx, yy, 0.1 * np.sin(xx) * np.cos(yy)], axis=-1).reshape(-1, 3)
    i = np.arange((side + 1) ** 2).reshape(side + 1, side + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


BOX = (0.4, 0.3, 0.2)


def boxes(b: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    return np.c_[rng.uniform(-8, 8, (b, 2)), rng.uniform(1.0, 3.0, b)], rng.uniform(-0.5, 0.5, (b, 3))


def energy_of(mass: float, moments: np.ndarray, v: np.ndarray, w_world: np.ndarray, rot: np.ndarray,
              z: np.ndarray) -> np.ndarray:
    """Total energy per frame (F,) of B equal boxes: kinetic, rotational (body-frame moments) and potential."""
    wb = np.einsum("fbji,fbj->fbi", rot, w_world)
    return (0.5 * mass * (v * v).sum(axis=(1, 2)) + 0.5 * (moments * wb * wb).sum(axis=(1, 2))
            + mass * 9.81 * z.sum(axis=1))


def box_faces(hull: np.ndarray) -> np.ndarray:
    """The 12 outward-wound triangles (12, 3) of a box's 8 corners, ordered as ours_bodies lists them."""
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    p = hull[tri]
    inward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.mean(axis=1)) < 0
    tri[inward] = tri[inward][:, ::-1]
    return tri


def ours_bodies(b: int, triangles: int, frames: int, vertices_only: bool = False) -> tuple[float, float, float]:
    """Seconds per frame, largest energy rise (relative) and deepest vertex below the field at the frames; the
    boxes' faces given (as bake_rigid_body gives them: edges and faces collide too) unless `vertices_only`."""
    v, t = height_field(triangles)
    tris = v[t]
    centres, angles = boxes(b)
    from keyanim_addon.core.rotation.quaternion import matrix_to_quat, quat_to_matrix
    from mathutils import Euler
    rot0 = np.array([np.array(Euler(a).to_matrix()) for a in angles])
    mass = 1.0
    moments = np.diag(rigid.box_inertia(mass, BOX))
    hull = np.array([[sx * BOX[0] / 2, sy * BOX[1] / 2, sz * BOX[2] / 2] for sx in (-1, 1) for sy in (-1, 1)
                     for sz in (-1, 1)])
    sub = 8
    faces = None if vertices_only else [box_faces(hull)] * b
    t0 = time.perf_counter()
    run = rigid_contact.simulate(np.full(b, mass), np.tile(moments, (b, 1)), np.tile(hull, (b, 1, 1)), centres,
                                 np.zeros((b, 3)), matrix_to_quat(rot0), np.zeros((b, 3)), 1 / (FPS * sub),
                                 frames * sub, surfaces=rigid_contact.Surfaces(None, tris), restitution=0.3,
                                 friction=0.5, faces=faces)
    dt = (time.perf_counter() - t0) / frames
    tr = run.trajectory
    r = quat_to_matrix(tr.quats[::sub])
    e = energy_of(mass, moments, tr.velocities[::sub], tr.omega[::sub], r, tr.centres[::sub, :, 2])
    verts = tr.centres[::sub, :, None] + np.einsum("fbij,kj->fbki", r, hull)
    below = verts[..., 2] - 0.1 * np.sin(verts[..., 0]) * np.cos(verts[..., 1])
    return dt, float(np.diff(e).max() / abs(e[0])), float(below.min())


def blender_bodies(b: int, triangles: int, frames: int) -> tuple[float, float, float]:
    """The same scene in Blender's rigid-body world, stepped by frame_set."""
    clear()
    scene = bpy.context.scene
    v, t = height_field(triangles)
    mesh = bpy.data.meshes.new("Field")
    mesh.from_pydata(v.tolist(), [], t.tolist())
    ground = bpy.data.objects.new("Field", mesh)
    scene.collection.objects.link(ground)
    bpy.context.view_layer.objects.active = ground
    bpy.ops.rigidbody.world_add()
    world = scene.rigidbody_world
    world.substeps_per_frame, world.solver_iterations = 8, 10
    world.point_cache.frame_start, world.point_cache.frame_end = 1, frames + 1
    bpy.ops.rigidbody.object_add(type="PASSIVE")
    ground.rigid_body.collision_shape = "MESH"
    ground.rigid_body.restitution, ground.rigid_body.friction = 1.0, 1.0
    centres, angles = boxes(b)
    objs = []
    for i in range(b):
        bm = bpy.data.meshes.new(f"Box{i}")
        hx, hy, hz = (s / 2 for s in BOX)
        bm.from_pydata([(sx * hx, sy * hy, sz * hz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], [],
                       [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)])
        o = bpy.data.objects.new(f"Box{i}", bm)
        scene.collection.objects.link(o)
        o.location, o.rotation_euler = centres[i], angles[i]
        bpy.context.view_layer.objects.active = o
        bpy.ops.rigidbody.object_add(type="ACTIVE")
        o.rigid_body.mass, o.rigid_body.collision_shape = 1.0, "BOX"
        o.rigid_body.restitution, o.rigid_body.friction = 0.3, 0.5
        o.rigid_body.collision_margin = 0.0
        objs.append(o)
    scene.frame_set(1)
    poses = []
    t0 = time.perf_counter()
    for f in range(2, frames + 2):
        scene.frame_set(f)
        poses.append([np.array(o.matrix_world) for o in objs])
    dt = (time.perf_counter() - t0) / frames
    m = np.array(poses)
    c, r = m[:, :, :3, 3], m[:, :, :3, :3]
    vel = np.gradient(c, 1 / FPS, axis=0)
    dr = np.gradient(r, 1 / FPS, axis=0)
    w_skew = np.einsum("fbij,fbkj->fbik", dr, r)
    w = np.stack([w_skew[..., 2, 1], w_skew[..., 0, 2], w_skew[..., 1, 0]], axis=-1)
    e = energy_of(1.0, np.diag(rigid.box_inertia(1.0, BOX)), vel, w, r, c[..., 2])
    hull = np.array([[sx * BOX[0] / 2, sy * BOX[1] / 2, sz * BOX[2] / 2] for sx in (-1, 1) for sy in (-1, 1)
                     for sz in (-1, 1)])
    verts = c[:, :, None] + np.einsum("fbij,kj->fbki", r, hull)
    below = verts[..., 2] - 0.1 * np.sin(verts[..., 0]) * np.cos(verts[..., 1])
    return dt, float(np.diff(e[1:-1]).max() / abs(e[1])), float(below.min())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--bodies", type=int, default=100)
    ap.add_argument("--triangles", type=int, default=100_000)
    ap.add_argument("--body-frames", type=int, default=48)
    ap.add_argument("--quick", action="store_true", help="smaller scenes (benchmarks/summary.py)")
    ap.add_argument("--only", choices=("particles", "bodies"), help="run one of the two benchmarks")
    ap.add_argument("--vertices-only", action="store_true", help="rigid boxes collide by their corners only (no "
                    "edge and face contacts: what bake_rigid_body did before it passed the bodies' faces)")
    args = ap.parse_args()
    if args.quick:
        args.particles, args.frames, args.bodies, args.triangles, args.body_frames = 500, 50, 20, 20_000, 24
    if args.only != "bodies":
        particles(args)
    if args.only != "particles":
        bodies(args)


def particles(args: argparse.Namespace) -> None:
    theirs = blender_particles(args.particles, args.frames)
    ours = ours_particles(args.particles, args.frames)
    print(f"{args.particles} charged particles × {args.frames} frames: KeyAnim {1e3 * ours[0]:.1f} ms/frame "
          f"(momentum drift {ours[1]:.1e}, energy drift {ours[2]:.1e}), Blender particles {1e3 * theirs[0]:.1f} "
          f"ms/frame (momentum drift {theirs[1]:.1e}): ratio ours/Blender {ours[0] / theirs[0]:.2f}")


def bodies(args: argparse.Namespace) -> None:
    theirs = blender_bodies(args.bodies, args.triangles, args.body_frames)
    ours = ours_bodies(args.bodies, args.triangles, args.body_frames, args.vertices_only)
    print(f"{args.bodies} rigid boxes on {args.triangles} triangles × {args.body_frames} frames"
          f"{' (corners only)' if args.vertices_only else ''}: KeyAnim "
          f"{1e3 * ours[0]:.0f} ms/frame (largest energy rise {ours[1]:.1e} of the start, deepest vertex "
          f"{ours[2]:.1e}), Blender rigid-body world {1e3 * theirs[0]:.0f} ms/frame (energy rise {theirs[1]:.1e}, "
          f"deepest {theirs[2]:.1e}): ratio ours/Blender {ours[0] / theirs[0]:.2f}")


if __name__ == "__main__":
    main()
