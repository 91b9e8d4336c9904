"""The rigid bake of a ball joint with limits (keyanim.add_joint(kind="BALL", use_limits=True), issue 17): its Limit
Rotation bounds each Euler angle of the joint Empty's rotation, and the bake keys the Empty's Euler channels so that,
evaluated through Blender at every step, the rod stays within the limits, follows an independent core run (the rod's
closed-form box inertia, the same bounds) within the key tolerance, and Blender's own Limit Rotation changes (almost)
nothing; limits that have no one-sided model are refused with nothing changed, and restore puts the joint back."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from .conftest import module
from .test_joints_bake import DENSITY, box, core_rod, hanging_rods

TILT = 0.3
SPIN = (2.5, 0.0, 0.0)  # the rod swings about y from its tilt and about x from this spin: it meets two angles' bounds


def rotations(objs, base, steps) -> np.ndarray:
    """Each object's world rotation in the base's frame (F, len(objs), 3, 3), unit columns, as Blender evaluates
    the scene at the (sub)frames `steps`."""
    inv = np.linalg.inv(np.array(base.matrix_world)[:3, :3])
    out = []
    for f in steps:
        bpy.context.scene.frame_set(int(f), subframe=float(f - int(f)))
        rs = [inv @ np.array(o.matrix_world)[:3, :3] for o in objs]
        out.append([r / np.linalg.norm(r, axis=0) for r in rs])
    return np.array(out)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angles (radians) of the rotations aᵀ·b (..., 3, 3)."""
    c = (np.einsum("...ji,...ji->...", a, b) - 1.0) / 2.0
    s = np.linalg.norm(np.einsum("...ji,...jk->...ik", a, b) - np.einsum("...ji,...jk->...ki", a, b), axis=(-2, -1))
    return np.arctan2(s / (2 * math.sqrt(2)), c)


def core_ball_rod(limits, frames: int, fps: float):
    """The rod of the test (box of SIZE, DENSITY, hanging from the origin tilted TILT about y, spun SPIN) on a ball
    joint whose Euler angles (XYZ) of its turn since the start are bounded by `limits`, by core.dynamics.joints:
    the rod's rotations per step and the run."""
    c, s = math.cos(TILT), math.sin(TILT)
    r = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    rr, run = core_rod("BALL", r, (0, 0, 1), limits, 0.0, SPIN, frames, fps, order="XYZ")
    return rr @ r.T, run


def test_a_limited_ball_joint_stays_within_its_limits_through_blender(keyanim, clean_scene):
    compat = module("keyanim_addon.blender.compat")
    euler = module("keyanim_addon.core.rotation.euler")
    bake = module("keyanim_addon.blender.dynamics.joint_bake")
    base = box("Base", (0.3, 0.3, 0.1), offset=(0.0, 0.0, 0.05))
    rods, pivots = hanging_rods([TILT])
    bound = 0.5
    j = keyanim.add_joint(rods[0], base, "BALL", use_pivot=True, pivot=tuple(pivots[0]), use_limits=True,
                          angle_min=-bound, angle_max=bound)
    rest = rotations(rods, base, [1])[0, 0]
    frames = 36
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=frames + 1, density=DENSITY, tolerance=1e-5,
                            velocity=(0.0, 0.0, 0.0), angular_velocity=SPIN)
    core, run = core_ball_rod((-bound, bound), frames, fps)
    sub = bake.SUBSTEPS
    steps = 1.0 + np.arange(frames * sub + 1) / sub
    evaluated = rotations([rods[0], j], base, steps)
    turned = evaluated[:, 0] @ rest.T  # the rod's turn since the start, as the Empty's rotation
    angles = euler.matrix_to_euler(evaluated[:, 1], "XYZ")
    fcurves = [compat.find_fcurve(j, "rotation_euler", i) for i in range(3)]
    keyed = np.array([[fc.evaluate(f) for fc in fcurves] for f in steps])
    dense = np.array([[fc.evaluate(f) for fc in fcurves] for f in np.linspace(1.0, frames + 1.0, 10 * frames * sub)])
    limit_change = angle_between(euler.euler_to_matrix(keyed, "XYZ"), evaluated[:, 1])
    core_err = angle_between(core, turned)
    hit = np.array([e[0] for e in run.events]) * fps + 1.0
    far = np.abs(steps[:, None] - hit[None]).min(axis=1) > 1.0
    sides = sorted({e[2] for e in run.events})
    print(f"limited ball: {len(run.events)} hits ({', '.join(sides)}), {len(fcurves[0].keyframe_points)} keys per "
          f"channel, mode {j.rotation_mode}; evaluated angles past ±{bound} by {np.abs(angles).max() - bound:+.1e}, "
          f"the curves between steps by {np.abs(dense).max() - bound:+.1e}; off the core by {core_err.max():.1e} rad "
          f"(further than a frame from a hit: {core_err[far].max():.1e}); Blender's Limit Rotation turns the keyed "
          f"rotation by {limit_change.max():.1e} rad; joint residual {run.residual.max():.1e}")
    assert j.rotation_mode == "XYZ" and len({side.split()[1] for side in sides}) >= 2  # measured lower y, lower z
    assert np.abs(angles).max() <= bound + 1e-6 and np.abs(dense).max() <= bound  # measured 7e-8 (float32), 0
    assert limit_change.max() < 1e-6  # measured 7.2e-8 rad: the limit changes nothing but float32 rounding
    assert core_err[far].max() < 2e-5 and core_err.max() < 5e-5  # measured 3.3e-6, 4.2e-6 (key tolerance 1e-5 rad)


def test_ball_limits_without_a_model_are_refused_and_restore_puts_the_joint_back(keyanim, clean_scene):
    guard = module("keyanim_addon.blender.guard")
    compat = module("keyanim_addon.blender.compat")
    base = box("Base", (0.3, 0.3, 0.1))
    rods, pivots = hanging_rods([TILT])
    j = keyanim.add_joint(rods[0], base, "BALL", use_pivot=True, pivot=tuple(pivots[0]), use_limits=True,
                          angle_min=-0.5, angle_max=0.5)
    limit = next(c for c in j.constraints if c.type == "LIMIT_ROTATION")
    bpy.context.scene.frame_set(1)
    before = guard.fingerprint()
    cases = ((dict(min_y=-1.6, max_y=1.6), r"middle Euler angle \(Y of XYZ\) within ±85°"),
             (dict(use_limit_x=False, use_limit_z=False), r"allows \|x\| \+ \|y\| \+ \|z\| up to 389°"),
             (dict(euler_order="YXZ", min_x=-1.6), r"middle Euler angle \(X of YXZ\)"),
             (dict(influence=0.5), "influence 0.5"),
             (dict(min_z=0.9), "min_z 0.9 above max_z 0.5"),
             (dict(max_x=math.nan), "max_x = nan"))
    for change, message in cases:
        old = {k: getattr(limit, k) for k in change}
        for k, v in change.items():
            setattr(limit, k, v)
        with pytest.raises(RuntimeError, match=message):
            keyanim.bake_rigid_body(rods, frame_start=1, frame_end=13, density=DENSITY)
        for k, v in old.items():
            setattr(limit, k, v)
        assert guard.fingerprint() == before, change
    mode = j.rotation_mode
    keyanim.bake_rigid_body(rods, frame_start=1, frame_end=13, density=DENSITY, angular_velocity=SPIN)
    assert j.rotation_mode == "XYZ" and len(list(compat.fcurves(j))) == 3
    keyanim.restore_rigid_body(rods)
    assert j.rotation_mode == mode and not len(list(compat.fcurves(j)))
