"""Rigid bodies linked by hinge, ball and slider joints (course sections 6 and 8), so that a chain of separate
bodies swings, tumbles and slides as linked.

Maximal coordinates: every body keeps its own centre, orientation and momenta (as in `rigid.simulate`), and each
joint is a set of holonomic constraints between two bodies, a dynamic child and a parent that is either another
dynamic body or a kinematic one (its pose prescribed per step, e.g. a keyed object):

- BALL (3 rows): the pivot fixed in the parent and the pivot fixed in the child coincide.
- HINGE (5 rows): the ball's, plus the hinge axis fixed in the child stays perpendicular to the two directions
  fixed in the child that were perpendicular to it at rest (the child turns only about the parent's axis).
- SLIDER (5 rows): the relative orientation stays the rest one (3 rows), and the child's anchor stays on the
  parent's line through the parent's anchor (2 rows): it moves only along the axis.

Integration by RATTLE (Andersen 1983) on the splitting of `rigid`: half kick of gravity, constraint impulses at
the step's start chosen by Newton iterations so that after the drift (each body's exact-axis free rotation, Strang splitting) every
constraint holds to `tolerance`, half kick, then the velocities projected on the joints' velocity constraints at
the new positions. Constraints therefore hold at every step to the tolerance (1e-12 by default, in length units
for pivots and offsets, radians for axes); the energy error stays bounded (no drift) as for a symplectic method.
Cost: one dense solve of the joints' rows per Newton iteration (3 iterations a step are typical), about 1-2 ms a
step for a few bodies.

Limits (HINGE: `lower` ≤ angle ≤ `upper` about the axis, radians from the rest pose; SLIDER: `lower` ≤ offset ≤
`upper` along the axis, length units from the rest anchor) are one-sided constraints g ≤ 0. A step whose free drift
would cross a limit is cut at the crossing (the fraction found by Illinois regula falsi on the drift, then the limit
held as an equality row of that drift, so the pose ends on it to `tolerance`): the arrival rate there is the
integrator's, and an impulse along the limit's row turns it into −`restitution` times it (0: the motion stops). A
limit that the motion presses (its free drift would cross it from contact) is an equality row of the step's
position and velocity stages while its impulse pushes; it is dropped the step the motion pulls away. A second hit of
the same limit within one step is taken as inelastic (a bounce shorter than a step cannot be resolved), so a
bouncing joint comes to rest instead of bouncing ever faster (Zeno).

BALL limits bound each Euler angle θ_n (in an Euler order, as Blender's Limit Rotation does) of the rotation
E = F_pᵀ·R_parentᵀ·R_child·F_c of a frame fixed in the child against a frame fixed in the parent: each finite bound
is a one-sided row g = ±(θ_n − bound) ≤ 0 whose Jacobian is the row n of the inverse Euler-rate matrix (θ̇ = M⁻¹·Ω,
Ω the relative angular velocity in the parent's frame), handled as a hinge's limit (cut at the crossing, restitution,
pressed rows held, several at a corner solved together). The rows are smooth while the middle angle stays off gimbal
lock: a limited ball joint must bound its middle angle within ±MIDDLE_LIMIT (85°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from ..rotation import euler as _euler
from . import collide, joint_contact
from .rigid import Trajectory, _bodies, _matrix, _state, check_run, free_rotation
from .rigid_contact import Surfaces

KINDS = ("HINGE", "BALL", "SLIDER")
ROWS = {"BALL": 3, "HINGE": 5, "SLIDER": 5}
MIDDLE_LIMIT = math.radians(85.0)
"""The widest bound a limited ball joint may put on its middle Euler angle: its rows grow as 1/cos of that angle
(11.5 at 85°) and turn singular at gimbal lock (90°)."""
NO_BOUNDS = (-math.inf, -math.inf, -math.inf), (math.inf, math.inf, math.inf)


@dataclass(frozen=True)
class Joint:
    """A joint between `parent` (a dynamic body index ≥ 0, or −1 − k for kinematic body k) and the dynamic body
    `child`, with its anchors and axes fixed in each body's frame (the principal frame of a dynamic body)."""
    kind: str
    parent: int
    child: int
    parent_anchor: np.ndarray
    child_anchor: np.ndarray
    parent_axis: np.ndarray
    child_axis: np.ndarray
    rest: np.ndarray
    """R_parentᵀ·R_child at rest (the slider keeps it)."""
    lower: float = -math.inf
    """The lowest hinge angle (radians) or slider offset (length) from the rest pose; −inf: no limit."""
    upper: float = math.inf
    """The highest hinge angle or slider offset from the rest pose; +inf: no limit."""
    restitution: float = 0.0
    """The share of the arrival rate a limit gives back, reversed (0: the motion stops there, 1: elastic)."""
    order: str = "XYZ"
    """The Euler order of a BALL joint's limits ('XYZ': E = R_z·R_y·R_x, Blender's)."""
    euler_lower: tuple = NO_BOUNDS[0]
    """A BALL joint's lowest Euler angles (x, y, z) of E (radians; −inf: free)."""
    euler_upper: tuple = NO_BOUNDS[1]
    """A BALL joint's highest Euler angles (x, y, z) of E (radians; +inf: free)."""
    parent_frame: Optional[np.ndarray] = None
    """F_p: the limits' frame fixed in the parent (columns in the parent's frame); None: the identity."""
    child_frame: Optional[np.ndarray] = None
    """F_c: the limits' frame fixed in the child (columns in the child's frame); None: the identity."""


@dataclass(frozen=True)
class Kinematic:
    """Bodies whose poses are prescribed at every step: positions (S+1, K, 3), rotations (S+1, K, 3, 3)."""
    positions: np.ndarray
    rotations: np.ndarray


@dataclass
class JointRun:
    """The trajectory, the largest constraint residual after each step (units of length for pivots and slider
    offsets, radians for axes and the slider's rotation), the Newton iterations each step took, the largest
    distance past a limit after each step, and the limits' hits as (time, joint, "lower" or "upper" (a ball's with
    its Euler angle: "upper x"), arrival rate, rebound rate) with rates of the angle or offset towards the limit."""
    trajectory: Trajectory
    residual: np.ndarray
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    overshoot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    events: list = field(default_factory=list)
    penetration: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """How deep the deepest body vertex is behind a surface after each step (0 without surfaces)."""
    impacts: list = field(default_factory=list)
    """The contacts' hits as (time, body, world point, normal, arrival rate, rebound rate), rates of the vertex
    towards the surface."""


def _unit(v: Sequence[float], name: str) -> np.ndarray:
    """A finite non-zero vector scaled to unit length; ValueError naming it otherwise."""
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not (math.isfinite(n) and n > 1e-12):
        raise ValueError(f"{name} must be a finite non-zero vector, got {tuple(v)}")
    return v / n


def check_limits(kind: str, lower: float, upper: float, restitution: float) -> None:
    """ValueError unless the limits are numbers with lower ≤ 0 ≤ upper (the rest pose within them; ±inf: no limit),
    a BALL joint has none, and the restitution is within [0, 1]."""
    lo, hi, e = float(lower), float(upper), float(restitution)
    if math.isnan(lo) or math.isnan(hi) or lo == math.inf or hi == -math.inf:
        raise ValueError(f"joint limits must be numbers (lower may be -inf, upper +inf), got {lo:g}, {hi:g}")
    if not lo <= hi:
        raise ValueError(f"the joint's lower limit {lo:g} is above its upper limit {hi:g}")
    if not lo <= 0.0 <= hi:
        raise ValueError(f"the joint's rest pose (0) is outside its limits {lo:g}..{hi:g}")
    if kind == "BALL" and (math.isfinite(lo) or math.isfinite(hi)):
        raise ValueError("a ball joint's limits are Euler-angle bounds (Joint.euler_lower / euler_upper), not an "
                         "angle range")
    if not (math.isfinite(e) and 0.0 <= e <= 1.0):
        raise ValueError(f"the limit restitution must be within [0, 1], got {e:g}")


def check_ball_limits(lower: Sequence[float], upper: Sequence[float], order: str, restitution: float) -> None:
    """ValueError unless a ball joint's Euler bounds (x, y, z; radians, ±inf where free) are numbers with lower ≤
    upper per angle, the middle angle of `order` bounded on both sides within ±MIDDLE_LIMIT when any angle is
    limited (off gimbal lock, where the rows would turn singular), and the restitution within [0, 1]."""
    order = _euler.check_order(order)
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in (lower, upper))
    if np.isnan(lo).any() or np.isnan(hi).any() or (lo == math.inf).any() or (hi == -math.inf).any():
        raise ValueError(f"ball joint limits must be numbers (lower may be -inf, upper +inf), got {tuple(lo)}, "
                         f"{tuple(hi)}")
    for n, a in enumerate("xyz"):
        if not lo[n] <= hi[n]:
            raise ValueError(f"the ball joint's lower {a} limit {lo[n]:g} is above its upper limit {hi[n]:g}")
    check_limits("HINGE", -math.inf, math.inf, restitution)
    if not (np.isfinite(lo).any() or np.isfinite(hi).any()):
        return
    mid = "XYZ".index(order[1])
    if not (-MIDDLE_LIMIT - 1e-12 <= lo[mid] and hi[mid] <= MIDDLE_LIMIT + 1e-12):
        raise ValueError(f"a limited ball joint must bound its middle Euler angle ({order[1]} of {order}) within "
                         f"±{math.degrees(MIDDLE_LIMIT):g}° (gimbal lock at ±90° has no limit rows), got "
                         f"{lo[mid]:g}..{hi[mid]:g} rad: narrow it, or change the Euler order")


def euler_reach(lower: Sequence[float], upper: Sequence[float]) -> float:
    """The largest |θx| + |θy| + |θz| (radians) the Euler bounds allow, each angle read in (−π, π] as a matrix
    decomposition gives it (π for a free angle or a range that reaches ±π). Blender's Euler decomposition switches to
    the other triple (a ± π, π − b, c ± π) where this sum passes 3π/2, which a limit box must then stay below."""
    total = 0.0
    for lo, hi in zip(np.asarray(lower, float).reshape(3), np.asarray(upper, float).reshape(3)):
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 2 * math.pi:
            total += math.pi
            continue
        turns = math.floor((lo + math.pi) / (2 * math.pi))
        a, b = lo - 2 * math.pi * turns, hi - 2 * math.pi * turns  # a in [−π, π)
        total += math.pi if b >= math.pi else max(abs(a), abs(b))
    return total


def make_joint(kind: str, parent: int, child: int, pivot: Sequence[float], axis: Sequence[float],
               parent_pose: tuple[np.ndarray, np.ndarray], child_pose: tuple[np.ndarray, np.ndarray],
               limits: Optional[tuple] = None, restitution: float = 0.0, order: str = "XYZ",
               frames: Optional[tuple[np.ndarray, np.ndarray]] = None) -> Joint:
    """A joint at the world point `pivot` with the world `axis` (hinge axis, slider direction; ignored by BALL),
    from the two bodies' world poses (centre or origin (3,), rotation (3, 3)) at rest; `limits` (lower, upper)
    bound a hinge's angle (radians, right-handed about the axis) or a slider's offset along the axis from that
    rest pose, and a limit gives back `restitution` of the arrival rate.

    A BALL joint's `limits` bound the Euler angles (x, y, z; `order`) of E = F_pᵀ·F_c, the rotation of the world
    frame `frames[1]` fixed in the child against `frames[0]` fixed in the parent (world rotations at rest; default
    both the world axes, so E is the child's turn since rest): (lower, upper) as two (3,) arrays (±inf where free)
    or two numbers for all three angles; the rest E must be within them."""
    if kind not in KINDS:
        raise ValueError(f"joint kind must be one of {KINDS}, got {kind!r}")
    if parent == child:
        raise ValueError(f"body {child} cannot be jointed to itself")
    if child < 0:
        raise ValueError(f"the child of a joint must be a dynamic body (index ≥ 0), got {child}")
    p = np.asarray(pivot, dtype=np.float64).reshape(3)
    if not np.isfinite(p).all():
        raise ValueError(f"the pivot must be a finite point, got {tuple(p)}")
    a = _unit(axis, "the joint axis")
    (xa, ra), (xb, rb) = ((np.asarray(x, dtype=np.float64).reshape(3), np.asarray(r, dtype=np.float64).reshape(3, 3))
                          for x, r in (parent_pose, child_pose))
    if kind == "BALL":
        lo3, hi3 = NO_BOUNDS if limits is None else (np.broadcast_to(np.asarray(b, np.float64), (3,)) for b in limits)
        check_ball_limits(lo3, hi3, order, restitution)
        fp, fc = (np.eye(3), np.eye(3)) if frames is None else \
            (np.asarray(f, dtype=np.float64).reshape(3, 3) for f in frames)
        if not (np.isfinite(fp).all() and np.isfinite(fc).all()) or max(
                np.abs(f.T @ f - np.eye(3)).max() for f in (fp, fc)) > 1e-9:
            raise ValueError("the ball joint's limit frames must be rotation matrices")
        rest = _euler.matrix_to_euler(fp.T @ fc, order)
        for n in range(3):
            mid = _centre(lo3[n], hi3[n])
            value = mid + math.remainder(rest[n] - mid, 2 * math.pi)
            if not lo3[n] - 1e-9 <= value <= hi3[n] + 1e-9:
                raise ValueError(f"the ball joint's rest pose ({'xyz'[n]} = {rest[n]:g}) is outside its limits "
                                 f"{lo3[n]:g}..{hi3[n]:g}")
        return Joint(kind, int(parent), int(child), ra.T @ (p - xa), rb.T @ (p - xb), ra.T @ a, rb.T @ a, ra.T @ rb,
                     restitution=float(restitution), order=order, euler_lower=tuple(map(float, lo3)),
                     euler_upper=tuple(map(float, hi3)), parent_frame=ra.T @ fp, child_frame=rb.T @ fc)
    lo, hi = (-math.inf, math.inf) if limits is None else (float(limits[0]), float(limits[1]))
    check_limits(kind, lo, hi, restitution)
    return Joint(kind, int(parent), int(child), ra.T @ (p - xa), rb.T @ (p - xb), ra.T @ a, rb.T @ a, ra.T @ rb,
                 lo, hi, float(restitution))


def _centre(lo: float, hi: float) -> float:
    """The angle a ball limit's coordinate is read next to (the middle of its range, or its one bound)."""
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    return lo if math.isfinite(lo) else (hi if math.isfinite(hi) else 0.0)


def _perpendicular(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make a right-handed orthonormal frame with the unit vector a."""
    t = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, t)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _rotvec(r: np.ndarray) -> np.ndarray:
    """The rotation vector (axis × angle) of a rotation matrix near the identity (|angle| < π)."""
    w = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = float(np.linalg.norm(w))
    c = 0.5 * (np.trace(r) - 1.0)
    return w if s < 1e-12 else w * (math.atan2(s, c) / s)


def check_joints(joints: Sequence[Joint], bodies: int, kinematic: int) -> None:
    """ValueError unless every joint names existing bodies, each child hangs on one joint, and the joints make no
    loop (a tree of bodies hanging on dynamic or kinematic parents)."""
    parent_of: dict[int, int] = {}
    for j in joints:
        if j.kind not in KINDS:
            raise ValueError(f"joint kind must be one of {KINDS}, got {j.kind!r}")
        if not 0 <= j.child < bodies:
            raise ValueError(f"joint child {j.child} is not one of the {bodies} bodies")
        if not (0 <= j.parent < bodies or -kinematic <= j.parent < 0):
            raise ValueError(f"joint parent {j.parent} is neither one of the {bodies} bodies nor one of the "
                             f"{kinematic} kinematic ones")
        if j.parent == j.child:
            raise ValueError(f"body {j.child} cannot be jointed to itself")
        check_limits(j.kind, j.lower, j.upper, j.restitution)
        if j.kind == "BALL":
            check_ball_limits(j.euler_lower, j.euler_upper, j.order, j.restitution)
        if j.child in parent_of:
            raise ValueError(f"body {j.child} hangs on two joints: each body may hang on one (a tree, no loops)")
        parent_of[j.child] = j.parent
    for start in parent_of:
        seen, b = {start}, parent_of[start]
        while b in parent_of:
            if b in seen:
                raise ValueError(f"the joints make a loop through body {b}")
            seen.add(b)
            b = parent_of[b]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (np.cross costs ten times more on such small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _rows(j: Joint, xa: np.ndarray, ra: np.ndarray, xb: np.ndarray, rb: np.ndarray,
          perp: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, ...]:
    """Residual C (r,) and the Jacobian blocks (r, 3) of one joint: parent linear, parent angular, child linear,
    child angular (δC = Ja·δxa + Ja'·δθa + Jb·δxb + Jb'·δθb for small world displacements and rotations);
    `perp`: the two directions perpendicular to the child's axis (hinge) or the parent's (slider)."""
    n = ROWS[j.kind]
    arm_a, arm_b = ra @ j.parent_anchor, rb @ j.child_anchor
    d = (xb + arm_b) - (xa + arm_a)
    c = np.empty(n)
    la, aa, lb, ab = (np.zeros((n, 3)) for _ in range(4))
    if j.kind in ("BALL", "HINGE"):
        c[:3] = d
        la[:3], lb[:3] = -np.eye(3), np.eye(3)
        aa[:3], ab[:3] = _skew(arm_a), -_skew(arm_b)
    if j.kind == "HINGE":
        na = ra @ j.parent_axis
        for k, w in enumerate(perp):
            t = rb @ w
            g = _cross(na, t)
            c[3 + k] = na @ t
            aa[3 + k], ab[3 + k] = g, -g
    if j.kind == "SLIDER":
        c[:3] = _rotvec(rb @ j.rest.T @ ra.T)
        aa[:3], ab[:3] = -np.eye(3), np.eye(3)
        for k, w in enumerate(perp):
            t = ra @ w
            c[3 + k] = d @ t
            la[3 + k], lb[3 + k] = -t, t
            aa[3 + k] = _cross(t, arm_a + d)
            ab[3 + k] = _cross(arm_b, t)
    return c, la, aa, lb, ab


def _skew(v: np.ndarray) -> np.ndarray:
    """The matrix [v]× with [v]×·u = v × u."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _coordinate(j: Joint, xa: np.ndarray, ra: np.ndarray, xb: np.ndarray, rb: np.ndarray,
                perp: tuple[np.ndarray, np.ndarray]) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A hinge's angle (wrapped to (−π, π]) or a slider's offset from the rest pose, and its Jacobian rows (3,):
    parent linear, parent angular, child linear, child angular (valid where the joint's own rows hold)."""
    n = ra @ j.parent_axis
    zero = np.zeros(3)
    if j.kind == "HINGE":
        ua, ub = ra @ (j.rest @ perp[0]), rb @ perp[0]
        return math.atan2(float(_cross(ua, ub) @ n), float(ua @ ub)), zero, -n, zero, n
    arm_a, arm_b = ra @ j.parent_anchor, rb @ j.child_anchor
    d = (xb + arm_b) - (xa + arm_a)
    return float(d @ n), -n, _cross(n, d + arm_a), n, _cross(arm_b, n)


def _euler_coordinates(j: Joint, ra: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A ball joint's Euler angles (x, y, z; the principal triple, middle angle in [−π/2, π/2]) of
    E = F_pᵀ·R_aᵀ·R_b·F_c and their world angular rows w_n, the columns of (3, 3) (θ̇_n = w_n·(ω_b − ω_a)):
    Ω = F_pᵀ·R_aᵀ·(ω_b − ω_a) = M·θ̇ with M's columns R_C·R_B·e_A, R_C·e_B, e_C at the angles' positions (order
    'ABC'), so w_n = R_a·F_p·M⁻ᵀ·e_n."""
    fp = np.eye(3) if j.parent_frame is None else j.parent_frame
    fc = np.eye(3) if j.child_frame is None else j.child_frame
    angles = _euler.matrix_to_euler(fp.T @ (ra.T @ rb) @ fc, j.order)
    i, m, k = ("XYZ".index(c) for c in j.order)
    cols = np.empty((3, 3))
    part = angles.copy()
    part[i] = 0.0
    cols[:, i] = _euler.euler_to_matrix(part, j.order)[:, i]
    part[m] = 0.0
    cols[:, m] = _euler.euler_to_matrix(part, j.order)[:, m]
    cols[:, k] = np.eye(3)[k]
    return angles, (ra @ fp) @ np.linalg.inv(cols).T


class _System:
    """The joints' residuals and Jacobians over all dynamic bodies (6 columns each: linear, angular), and their
    limits' rows g = side·(coordinate − bound) ≤ 0 (side +1 for an upper, −1 for a lower limit)."""

    def __init__(self, joints: Sequence[Joint], bodies: int, kinematic: Optional[Kinematic], h: float,
                 contacts: Optional[joint_contact.ContactRows] = None):
        self.joints = list(joints)
        self.contacts = contacts
        self.perp = [_perpendicular(j.parent_axis if j.kind == "SLIDER" else j.child_axis) for j in self.joints]
        self.n = bodies
        self.rows = sum(ROWS[j.kind] for j in self.joints)
        self.limits = []
        self.axis: list[int] = []
        """Per limit row: the Euler angle a ball limit bounds (0 x, 1 y, 2 z), −1 for a hinge or slider."""
        ref = []
        for k, j in enumerate(self.joints):
            for n in (range(3) if j.kind == "BALL" else (-1,)):
                lo, hi = (j.euler_lower[n], j.euler_upper[n]) if n >= 0 else (j.lower, j.upper)
                for side, bound in ((-1.0, lo), (1.0, hi)):
                    if math.isfinite(bound):
                        self.limits.append((k, side, bound))
                        self.axis.append(n)
                        ref.append(_centre(lo, hi) if n >= 0 else 0.0)
        self.ref = np.array(ref, dtype=np.float64)
        """The hinge and Euler angles of the last accepted step (an angle is unwrapped next to it)."""
        self.kin = kinematic
        if kinematic is not None:
            p, r = kinematic.positions, kinematic.rotations
            self.kin_v = np.gradient(p, h, axis=0) if len(p) > 1 else np.zeros_like(p)
            dr = np.gradient(r, h, axis=0) if len(r) > 1 else np.zeros_like(r)
            s = np.einsum("tkij,tklj->tkil", dr, r)
            s = 0.5 * (s - np.swapaxes(s, -1, -2))
            self.kin_w = np.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], axis=-1)
            self._kin_cache: tuple = (None, None)

    def kin_at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The kinematic bodies' positions, rotations, velocities and angular velocities at the step index s (a
        fraction between steps: linear in the samples, rotations re-orthonormalised)."""
        last = len(self.kin.positions) - 1
        i = min(int(math.floor(s)), last)
        f = s - i
        if f <= 0.0 or i >= last:
            return self.kin.positions[i], self.kin.rotations[i], self.kin_v[i], self.kin_w[i]
        if self._kin_cache[0] == s:
            return self._kin_cache[1]
        lerp = [(1.0 - f) * a[i] + f * a[i + 1] for a in (self.kin.positions, self.kin.rotations, self.kin_v,
                                                           self.kin_w)]
        u, _, vt = np.linalg.svd(lerp[1])
        lerp[1] = u @ vt
        self._kin_cache = (s, tuple(lerp))
        return self._kin_cache[1]

    @property
    def one_sided(self) -> int:
        """The number of one-sided rows this step: the joints' limits, then the contact rows."""
        return len(self.limits) + (self.contacts.count if self.contacts is not None else 0)

    @property
    def touching_surfaces(self) -> bool:
        """Whether this step has contact rows (their velocity stages are solved by joint_contact)."""
        return self.contacts is not None and self.contacts.count > 0

    def pose(self, b: int, x: np.ndarray, r: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        """World centre and rotation of body b (dynamic ≥ 0, kinematic < 0 at step index s)."""
        if b >= 0:
            return x[b], r[b]
        p, rot, _, _ = self.kin_at(s)
        return p[-1 - b], rot[-1 - b]

    def _bias(self, parent: int, s: float, la: np.ndarray, aa: np.ndarray) -> np.ndarray:
        """J_kin·u_kin of rows whose parent is kinematic."""
        _, _, kv, kw = self.kin_at(s)
        return la @ kv[-1 - parent] + aa @ kw[-1 - parent]

    def evaluate(self, x: np.ndarray, r: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residual C (R,), Jacobian J (R, 6B) of the dynamic bodies, and J_kin·u_kin (R,) of the kinematic ones
        at step index s (their velocities by central differences)."""
        c = np.empty(self.rows)
        jac = np.zeros((self.rows, 6 * self.n))
        bias = np.zeros(self.rows)
        row = 0
        for j, perp in zip(self.joints, self.perp):
            xa, ra = self.pose(j.parent, x, r, s)
            xb, rb = self.pose(j.child, x, r, s)
            cj, la, aa, lb, ab = _rows(j, xa, ra, xb, rb, perp)
            sl = slice(row, row + len(cj))
            c[sl] = cj
            if j.parent >= 0:
                jac[sl, 6 * j.parent:6 * j.parent + 3], jac[sl, 6 * j.parent + 3:6 * j.parent + 6] = la, aa
            else:
                bias[sl] = self._bias(j.parent, s, la, aa)
            jac[sl, 6 * j.child:6 * j.child + 3], jac[sl, 6 * j.child + 3:6 * j.child + 6] = lb, ab
            row += len(cj)
        return c, jac, bias

    def limit_name(self, row: int) -> str:
        """'lower' or 'upper' for a hinge's or slider's limit row, with the angle for a ball's ('upper x')."""
        side = "upper" if self.limits[row][1] > 0 else "lower"
        return side if self.axis[row] < 0 else f"{side} {'xyz'[self.axis[row]]}"

    def limit_rows(self, x: np.ndarray, r: np.ndarray, s: float) -> tuple[np.ndarray, ...]:
        """The limits' g (L,), Jacobian (L, 6B), kinematic bias (L,) and joint coordinates (L,) at step index s."""
        nl = len(self.limits)
        g, jac, bias, coord = np.empty(nl), np.zeros((nl, 6 * self.n)), np.zeros(nl), np.empty(nl)
        balls: dict = {}
        for row, (k, side, bound) in enumerate(self.limits):
            j = self.joints[k]
            xa, ra = self.pose(j.parent, x, r, s)
            xb, rb = self.pose(j.child, x, r, s)
            if j.kind == "BALL":
                if k not in balls:
                    balls[k] = _euler_coordinates(j, ra, rb)
                value, ab = balls[k][0][self.axis[row]], balls[k][1][:, self.axis[row]]
                la, aa, lb = np.zeros(3), -ab, np.zeros(3)
            else:
                value, la, aa, lb, ab = _coordinate(j, xa, ra, xb, rb, self.perp[k])
            if j.kind != "SLIDER":
                value = self.ref[row] + math.remainder(value - self.ref[row], 2 * math.pi)
            coord[row], g[row] = value, side * (value - bound)
            if j.parent >= 0:
                jac[row, 6 * j.parent:6 * j.parent + 3], jac[row, 6 * j.parent + 3:6 * j.parent + 6] = side * la, side * aa
            else:
                bias[row] = side * self._bias(j.parent, s, la, aa)
            jac[row, 6 * j.child:6 * j.child + 3], jac[row, 6 * j.child + 3:6 * j.child + 6] = side * lb, side * ab
        if self.touching_surfaces:
            gc, jc, bc = self.contacts.evaluate(x, r, s, self.n)
            g, jac, bias = np.concatenate([g, gc]), np.vstack([jac, jc]), np.concatenate([bias, bc])
        return g, jac, bias, coord


def _inverse_mass(mass: np.ndarray, moments: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Block-diagonal inverse mass (6B, 6B): 1/m on the linear, R·I⁻¹·Rᵀ on the angular columns."""
    n = len(mass)
    blocks = np.zeros((n, 2, 3, n, 2, 3))
    b = np.arange(n)
    blocks[b, 0, :, b, 0, :] = np.eye(3) / mass[:, None, None]
    blocks[b, 1, :, b, 1, :] = np.einsum("bij,bj,bkj->bik", r, 1.0 / moments, r)
    return blocks.reshape(6 * n, 6 * n)


def _solve_rank(a: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """a⁻¹·rhs by least squares, directions below 1e-10 of the largest singular value dropped (contact rows of
    several vertices on one face are redundant with each other and the joints)."""
    return np.linalg.lstsq(a, rhs, rcond=1e-10)[0]


def _eliminate(w: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The inverse mass the equality `rows` leave (velocity change per impulse once they are held):
    W − W·Jᵀ(J·W·Jᵀ)⁺·J·W."""
    if not len(rows):
        return w
    wj = rows @ w
    return w - wj.T @ _solve_rank(rows @ w @ rows.T, wj)


def _solve(a: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """a⁻¹·rhs, by least squares when the joints are redundant (a singular)."""
    try:
        return np.linalg.solve(a, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(a, rhs, rcond=None)[0]


@dataclass
class _State:
    """Centres, velocities, unit quaternions and body-frame angular momenta of the dynamic bodies."""
    x: np.ndarray
    v: np.ndarray
    q: np.ndarray
    m: np.ndarray


@dataclass
class _Drift:
    """One position stage's end: the state (velocities at the half kick), the joints' residual, the limits' g and
    coordinates, the impulses on the active limit rows and the Newton iterations."""
    state: _State
    residual: np.ndarray
    g: np.ndarray
    coord: np.ndarray
    pushes: np.ndarray
    iterations: int
    rows: tuple = ()
    """The one-sided rows held in this drift (their impulses are `pushes`)."""
    pinned: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The static friction impulses of the stuck contacts (two per contact)."""


class _Integrator:
    """RATTLE steps of the jointed bodies, cut at the limits' crossings."""

    def __init__(self, system: _System, mass: np.ndarray, moments: np.ndarray, g: np.ndarray, h: float,
                 tolerance: float, max_iterations: int, scale: float, t0: float):
        self.sys, self.mass, self.moments, self.g, self.h = system, mass, moments, g, h
        self.tol, self.max_iterations, self.t0 = tolerance * scale, max_iterations, t0
        self.contact = 1e3 * self.tol
        """A limit whose g is within this of 0 touches (its crossing is a press, not a hit)."""
        self.events: list[tuple[float, int, str, float, float]] = []
        self.impacts: list[tuple] = []

    def drift(self, st: _State, hsub: float, s0: float, s1: float, active: Sequence[int],
              stick: Sequence[int] = ()) -> _Drift:
        """The position stage from step index s0 to s1 (length hsub): the impulses along the joints' rows and the
        `active` limits' rows at the start that make them all hold at the end to the tolerance; the contact rows
        `stick` (among the active ones) also keep their vertex where it was along the surface (static friction)."""
        sys, nb = self.sys, len(self.mass)
        active = list(active)
        nl = len(sys.limits)
        r0 = _matrix(st.q)
        _, j0, _ = sys.evaluate(st.x, r0, s0)
        if active:
            j0 = np.vstack([j0, sys.limit_rows(st.x, r0, s0)[1][active]])
        pin = sys.contacts.pin(st.x, r0, s0, [k - nl for k in stick]) if len(stick) else None
        if pin is not None:
            j0 = np.vstack([j0, sys.contacts.pin_rows(st.x, r0, pin, 0.0)[1]])
        w0 = _inverse_mass(self.mass, self.moments, r0)
        v_half = st.v + 0.5 * hsub * self.g
        l_world = np.einsum("bij,bj->bi", r0, st.m)
        impulse = np.zeros(len(j0))
        a = hsub * (j0 @ w0 @ j0.T)
        rank = any(k >= len(sys.limits) for k in active)
        for it in range(self.max_iterations):
            gen = (j0.T @ impulse).reshape(nb, 2, 3)
            vh = v_half + gen[:, 0] / self.mass[:, None]
            mb = np.einsum("bji,bj->bi", r0, l_world + gen[:, 1])
            x1 = st.x + hsub * vh
            q1, m1 = free_rotation(st.q, mb, self.moments, hsub, order=2)
            r1 = _matrix(q1)
            c, j1, _ = sys.evaluate(x1, r1, s1)
            lim = sys.limit_rows(x1, r1, s1) if sys.one_sided else None
            full = np.concatenate([c, lim[0][active]]) if active else c
            if pin is not None:
                gp, jp = sys.contacts.pin_rows(x1, r1, pin, hsub)
                full = np.concatenate([full, gp])
            if not len(full) or np.abs(full).max() <= self.tol:
                break
            if it > 0:
                j_end = np.vstack([j1, lim[1][active]]) if active else j1
                a = hsub * ((np.vstack([j_end, jp]) if pin is not None else j_end) @ w0 @ j0.T)
            impulse -= (_solve_rank if rank else _solve)(a, full)
        else:
            raise ValueError(f"the joints could not be held at t = {self.t0 + s1 * self.h:.6g} s (residual "
                             f"{np.abs(full).max():.2e} after {self.max_iterations} iterations): take a smaller step")
        empty = np.zeros(0)
        held = sys.rows + len(active)
        return _Drift(_State(x1, vh, q1, m1), c, lim[0] if lim else empty, lim[3] if lim else empty,
                      impulse[sys.rows:held], it + 1, tuple(active), impulse[held:])

    def pressed_drift(self, st: _State, hsub: float, s0: float, s1: float, touching: set,
                      stick: Sequence[int] = ()) -> tuple[_Drift, list]:
        """The drift with the touching limits it would cross held as equalities while they push (an active set),
        the pressed contact rows of `stick` also held in place along the surface while their friction impulse
        stays within μ times their normal one; the drift and its active limits."""
        active: list[int] = []
        dropped: set = set()
        stick = set(stick)
        used: list[int] = []
        d = self.drift(st, hsub, s0, s1, active)
        for _ in range(2 * self.sys.one_sided + 2 + len(stick)):
            pulling = [k for k, p in zip(active, d.pushes) if p > 0.0]
            if pulling:
                active = [k for k in active if k not in pulling]
                dropped.update(pulling)
            push = dict(zip(active, d.pushes))
            cont, nl = self.sys.contacts, len(self.sys.limits)
            slipping = [k for n, k in enumerate(used) if k in push and float(np.linalg.norm(d.pinned[2 * n:2 * n + 2]))
                        > cont.mu[cont.body[k - nl]] * -push[k] + 1e-15]
            stick -= set(slipping)
            pressed = [k for k in touching if d.g[k] > self.tol and k not in active and k not in dropped]
            active = sorted(active + pressed)
            want = [k for k in active if k in stick]
            if not pulling and not pressed and want == used:
                break
            used = want
            d = self.drift(st, hsub, s0, s1, active, used)
        return d, active

    def sticking(self, st: _State, s: float, touching: set) -> list[int]:
        """The touching contact rows with friction whose vertex does not slide (tangential speed within the
        contact tolerance per step): static friction may hold them in place over the drift."""
        sys, nl = self.sys, len(self.sys.limits)
        cont = sys.contacts
        rows = [k for k in sorted(touching) if k >= nl and cont.mu[cont.body[k - nl]] > 0]
        if not rows:
            return []
        r = _matrix(st.q)
        if cont.links:  # a pin holds a point still in the world: not on another link, which moves
            linked = cont.linked(st.x, r, s, len(self.mass))
            rows = [k for k in rows if not linked[k - nl]]
            if not rows:
                return []
        jt, bt = sys.contacts.tangents(st.x, r, s, len(self.mass), np.asarray(rows) - nl)
        slide = np.linalg.norm((jt @ self._velocity(st, r) + bt).reshape(-1, 2), axis=1)
        return [k for k, v in zip(rows, slide) if v * self.h <= self.contact]

    def rates(self, st: _State, s: float) -> tuple[np.ndarray, np.ndarray]:
        """The limits' g and rates ġ at a state."""
        if not self.sys.one_sided:
            return np.zeros(0), np.zeros(0)
        r = _matrix(st.q)
        g, jac, bias, _ = self.sys.limit_rows(st.x, r, s)
        omega = np.einsum("bij,bj->bi", r, st.m / self.moments)
        return g, jac @ np.concatenate([st.v, omega], axis=1).reshape(-1) + bias

    def project(self, st: _State, s: float, rows: Sequence[int] = (), targets: Sequence[float] = ()) -> np.ndarray:
        """Remove (in place) the velocities that break the joints at step index s, and set the rates of the limit
        `rows` to `targets`: the least-kinetic-energy impulses that make J·u + J_kin·u_kin = target; their
        multipliers on the limit rows (negative: pushing)."""
        sys = self.sys
        if not sys.rows:
            return np.zeros(0)
        r = _matrix(st.q)
        _, jac, bias = sys.evaluate(st.x, r, s)
        target = np.zeros(sys.rows)
        if len(rows):
            _, jl, bl, _ = sys.limit_rows(st.x, r, s)
            jac, bias = np.vstack([jac, jl[list(rows)]]), np.concatenate([bias, bl[list(rows)]])
            target = np.concatenate([target, np.asarray(targets, dtype=np.float64)])
        wmat = _inverse_mass(self.mass, self.moments, r)
        omega = np.einsum("bij,bj->bi", r, st.m / self.moments)
        u = np.concatenate([st.v, omega], axis=1).reshape(-1)
        mu = _solve(jac @ wmat @ jac.T, target - (jac @ u + bias))
        gen = (jac.T @ mu).reshape(len(self.mass), 2, 3)
        st.v += gen[:, 0] / self.mass[:, None]
        l_world = np.einsum("bij,bj->bi", r, st.m) + gen[:, 1]
        st.m[:] = np.einsum("bji,bj->bi", r, l_world)
        return mu[sys.rows:]

    def settle(self, st: _State, s: float, keep: Sequence[int] = (), pushes: Optional[dict] = None) -> None:
        """The velocity stage at step index s: the joints' velocity rows, plus a rate 0 on every touching limit the
        motion presses into (while its impulse pushes); `keep` rows are never pressed (a hit's own row). With
        contact rows this step: `contact_stage`."""
        if self.sys.touching_surfaces:
            self.contact_stage(st, s, None, set(), pushes or {})
            return
        if not self.sys.limits:
            self.project(st, s)
            return
        before = _State(st.x, st.v.copy(), st.q, st.m.copy())
        self.project(st, s)
        g, rate = self.rates(st, s)
        touching = [k for k in np.flatnonzero(g >= -self.contact) if k not in keep]
        pressed = [k for k in touching if rate[k] > 0.0]
        for _ in range(2 * len(touching) + 1):
            if not pressed:
                return
            st.v[:], st.m[:] = before.v, before.m
            mu = self.project(st, s, pressed, np.zeros(len(pressed)))
            g, rate = self.rates(st, s)
            keep_on = [k for k, p in zip(pressed, mu) if p <= 0.0]
            more = [k for k in touching if k not in pressed and rate[k] > 1e-12]
            if len(keep_on) == len(pressed) and not more:
                return
            pressed = sorted(keep_on + more)
        return

    def contact_stage(self, st: _State, s: float, hit_row: Optional[int], hits: set, pushes: dict) -> None:
        """The velocity stage at step index s of a step with contact rows (in place): the joints' rows, then the
        touching one-sided rows (limits and contacts) by projected Gauss-Seidel on the inverse mass the joints
        leave: pushing only, rate 0 where pressed; at a hit (`hit_row`) every contact arriving faster than the
        resting speed gets −e times its arrival (0 for a second hit within the step: `hits`), the hit limit its
        joint's restitution. Then Coulomb friction at the loaded contacts with the joints and the loaded rows'
        rates held, within μ times each contact's normal impulse over the step: this stage's, the drift's `pushes`
        and the held rows' reaction to the friction itself (iterated to 1e-12), so that a contact sticks when μ
        exceeds the ratio of the static forces."""
        sys, nl, nb = self.sys, len(self.sys.limits), len(self.mass)
        cont = sys.contacts
        self.project(st, s)
        r = _matrix(st.q)
        g, jl, bl, _ = sys.limit_rows(st.x, r, s)
        rows = np.flatnonzero(g >= -self.contact)
        if hit_row is not None and hit_row not in rows:
            rows = np.sort(np.r_[rows, hit_row])
        if not len(rows):
            return
        _, jac, _ = sys.evaluate(st.x, r, s)
        w = _inverse_mass(self.mass, self.moments, r)
        wc = _eliminate(w, jac)
        jn, bn = jl[rows], bl[rows]
        u = self._velocity(st, r)
        rate = jn @ u + bn
        target = np.zeros(len(rows))
        if hit_row is not None:
            for pos, k in enumerate(rows):
                if rate[pos] <= 0.0:
                    continue
                if k < nl:
                    e = sys.joints[sys.limits[k][0]].restitution if k == hit_row and k not in hits else 0.0
                else:
                    b = int(cont.body[k - nl])
                    e = float(cont.e[b]) if k not in hits and rate[pos] > cont.slow else 0.0
                target[pos] = -e * rate[pos]
        delassus = jn @ wc @ jn.T
        free = float(np.einsum("ij,jk,ik->i", jn, w, jn).max())
        lam = joint_contact.even(delassus, rate, target, joint_contact.pgs(delassus, rate, target, scale=free))
        self._apply(st, r, wc @ (jn.T @ lam))
        if hit_row is not None:
            pos = int(np.flatnonzero(rows == hit_row)[0])
            after = float(jn[pos] @ self._velocity(st, r) + bn[pos])
            t_hit = self.t0 + s * self.h
            if hit_row < nl:
                self.events.append((t_hit, sys.limits[hit_row][0], sys.limit_name(hit_row), float(rate[pos]), after))
            else:
                _, _, _, p, normal, _ = cont.evaluate(st.x, r, s, nb, full=True)
                c = hit_row - nl
                self.impacts.append((t_hit, int(cont.body[c]), p[c], normal[c], float(rate[pos]),
                                     after))
        load = -(lam + np.array([pushes.get(int(k), 0.0) for k in rows]))
        crow = [pos for pos, k in enumerate(rows) if k >= nl and load[pos] > 0.0
                and cont.mu[cont.body[k - nl]] > 0.0]
        if not crow:
            return
        loaded = np.flatnonzero(load > 0.0)
        held = np.vstack([jac, jn[loaded]])
        wf = _eliminate(w, held)
        schur = held @ w @ held.T
        contact = rows[crow] - nl
        jt, bt = cont.tangents(st.x, r, s, nb, contact)
        rate_t = jt @ self._velocity(st, r) + bt
        a_t = jt @ wf @ jt.T
        free_t = float(np.einsum("ij,jk,ik->i", jt, w, jt).max())
        mu = cont.mu[cont.body[contact]]
        cap = mu * load[crow]
        for _ in range(30):  # the held rows' reaction to friction loads the contacts too (a sticking contact)
            lam_t = joint_contact.pgs(a_t, rate_t, np.zeros(len(jt)), cap, scale=free_t)
            reaction = np.zeros(len(rows))
            reaction[loaded] = _solve_rank(schur, held @ w @ (jt.T @ lam_t))[len(jac):]
            new_cap = mu * np.maximum(load[crow] + reaction[crow], 0.0)
            if np.abs(new_cap - cap).max() <= 1e-12 * max(float(new_cap.max()), 1e-300):
                break
            cap = new_cap
        self._apply(st, r, wf @ (jt.T @ lam_t))

    def _velocity(self, st: _State, r: np.ndarray) -> np.ndarray:
        """The generalised velocity (6B,): each body's velocity and world angular velocity."""
        omega = np.einsum("bij,bj->bi", r, st.m / self.moments)
        return np.concatenate([st.v, omega], axis=1).reshape(-1)

    def _apply(self, st: _State, r: np.ndarray, du: np.ndarray) -> None:
        """Add the generalised velocity change du (6B,) to the state (in place)."""
        du = du.reshape(len(self.mass), 2, 3)
        st.v += du[:, 0]
        st.m += self.moments * np.einsum("bji,bj->bi", r, du[:, 1])

    def advance(self, st: _State, i: int) -> tuple[_State, np.ndarray, int]:
        """One step from index i to i + 1, cut at every limit it hits: the new state, the joints' residual and the
        Newton iterations it took."""
        sys = self.sys
        if not sys.one_sided:
            d = self.drift(st, self.h, float(i), float(i + 1), [])
            new = d.state
            new.v = new.v + 0.5 * self.h * self.g
            self.settle(new, float(i + 1))
            return new, d.residual, d.iterations
        s, left, iterations = float(i), 1.0, 0
        hit: set = set()
        for _ in range(4 * sys.one_sided + 4):
            hsub = left * self.h
            g0, rate0 = self.rates(st, s)
            touching = {k for k in range(len(g0)) if g0[k] >= -self.contact and rate0[k] * hsub <= self.contact}
            d, active = self.pressed_drift(st, hsub, s, float(i + 1), touching, self.sticking(st, s, touching))
            iterations += d.iterations
            crossed = [k for k in range(len(d.g)) if d.g[k] > self.tol and k not in active]
            if not crossed:
                new = d.state
                new.v = new.v + 0.5 * hsub * self.g
                self.settle(new, float(i + 1), pushes=dict(zip(d.rows, d.pushes)))
                sys.ref[:] = d.coord
                return new, d.residual, iterations
            d, tau, k, its = self.crossing(st, hsub, s, left, active, crossed, g0, d.g)
            iterations += its
            new = d.state
            new.v = new.v + 0.5 * tau * hsub * self.g
            s_hit = s + tau * left
            if sys.touching_surfaces:
                self.contact_stage(new, s_hit, k, hit, dict(zip(d.rows, d.pushes)))
                hit.add(k)
                sys.ref[:] = d.coord
                st, s, left = new, s_hit, left * (1.0 - tau)
                if left <= 1e-12:
                    return st, d.residual, iterations
                continue
            self.settle(new, s_hit, keep=[k])
            _, rate = self.rates(new, s_hit)
            e = self.sys.joints[sys.limits[k][0]].restitution if k not in hit else 0.0
            others = [j for j in range(len(rate)) if j != k and abs(self.rates(new, s_hit)[0][j]) <= self.contact
                      and rate[j] > 0.0]
            self.project(new, s_hit, others + [k], [0.0] * len(others) + [-e * max(rate[k], 0.0)])
            self.events.append((self.t0 + s_hit * self.h, sys.limits[k][0], sys.limit_name(k),
                                float(rate[k]), float(-e * max(rate[k], 0.0))))
            hit.add(k)
            sys.ref[:] = d.coord
            st, s, left = new, s_hit, left * (1.0 - tau)
            if left <= 1e-12:
                return st, d.residual, iterations
        raise ValueError(f"the joint limits or contacts were hit more than {4 * sys.one_sided + 4} times within the "
                         f"step at t = {self.t0 + (i + 1) * self.h:.6g} s: take a smaller step")

    def crossing(self, st: _State, hsub: float, s: float, left: float, active: list, crossed: list,
                 g0: np.ndarray, g1: np.ndarray) -> tuple[_Drift, float, int, int]:
        """The first crossing of the limits `crossed` within the drift of hsub from index s: the drift that ends on
        the limit (its row held as an equality, with any other row that the cut drift still crosses: a corner), the
        fraction of hsub, the limit's row and the drifts it took."""
        span = float(s + left) - s
        tau_of = {k: (g0[k] / (g0[k] - g1[k]) if g0[k] < 0.0 else 0.0) for k in crossed}
        k = min(tau_of, key=tau_of.get)
        lo, hi, f_lo, f_hi = 0.0, 1.0, float(g0[k]), float(g1[k])
        its, side = 0, 0
        tau = tau_of[k]
        while f_lo < -self.contact and hi - lo > 1e-14:
            tau = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            d = self.drift(st, tau * hsub, s, s + tau * span, active)
            its += d.iterations
            f = float(d.g[k])
            if abs(f) <= self.contact:
                break
            if f > 0.0:
                hi, f_hi = tau, f
                if side == 1:
                    f_lo *= 0.5
                side = 1
            else:
                lo, f_lo = tau, f
                if side == -1:
                    f_hi *= 0.5
                side = -1
            if its > 60 * self.max_iterations:
                break
        held = set(active) | {k}
        for _ in range(self.sys.one_sided + 1):
            d = self.drift(st, tau * hsub, s, s + tau * span, sorted(held))
            its += d.iterations
            earlier = [j for j in range(len(d.g)) if d.g[j] > self.tol and j not in held]
            if not earlier:
                break
            k = earlier[0]  # crossed within the cut too (a corner of two limits): held with the first
            held.update(earlier)
        return d, tau, k, its


def simulate(mass: np.ndarray, moments: np.ndarray, centres: np.ndarray, velocities: np.ndarray,
             quats: np.ndarray, omega: np.ndarray, joints: Sequence[Joint], h: float, steps: int,
             gravity: Sequence[float] = (0.0, 0.0, -9.81), kinematic: Optional[Kinematic] = None,
             tolerance: float = 1e-12, max_iterations: int = 50, t0: float = 0.0,
             step: Callable[[int], None] = lambda done: None, hull: Optional[Sequence[np.ndarray]] = None,
             surfaces: Optional[Surfaces] = None, restitution: "float | Sequence[float]" = 0.5,
             friction: "float | Sequence[float]" = 0.5, faces: Optional[Sequence[np.ndarray]] = None) -> JointRun:
    """Integrate B jointed rigid bodies (principal moments; quats map principal frame → world, omega is the world
    angular velocity) under gravity for `steps` steps of h by RATTLE; every joint holds to `tolerance` after
    every step, and no joint passes its limits by more than it. The start velocities are first projected on the
    joints (what breaks them, or presses a limit the start touches, is removed).

    With `surfaces` (a ground and/or triangles, static (T, 3, 3) or per step (S+1, T, 3, 3)) the bodies' vertices
    `hull` (per body (K, 3), principal frame about the centre) collide with them (joint_contact), with each body's
    `restitution` and Coulomb `friction`: no vertex ends a step behind a surface by more than `tolerance` (scaled
    as the joints'); a vertex that starts behind one by more than 1e-6 of the bodies' size is refused (less, as
    float32 meshes placed on a floor can be, is pushed out in the first step).

    With `faces` (per body its closed mesh's triangles (F, 3, 3), principal frame about the centre) the links collide
    with each other too: the vertices (`hull`) of each body against the triangles of every other body that is not
    its joint's parent or child (a joint's own two bodies touch at the joint), as contact rows beside the surfaces'
    (restitution and friction of the vertex's body; a link's vertex that does not slide is not pinned on another
    link: kinetic friction only there). With `faces` the bodies also collide by edges and faces (joint_contact): their
    sharp edges against the colliders' sharp edges and the other links' sharp edges, the colliders' sharp vertices
    against their faces, each pair a contact row as a vertex is."""
    mass, moments = _bodies(mass, moments)
    nb = len(mass)
    x, v, q, w = _state(nb, centres, velocities, quats, omega)
    g, steps = check_run(nb, gravity, h, steps)
    if not (math.isfinite(tolerance) and tolerance > 0) or max_iterations < 1:
        raise ValueError("the tolerance must be positive and max_iterations at least 1")
    nk = 0
    if kinematic is not None:
        kp = np.asarray(kinematic.positions, dtype=np.float64)
        kr = np.asarray(kinematic.rotations, dtype=np.float64)
        if kp.ndim != 3 or kp.shape[0] != steps + 1 or kp.shape[2] != 3 or kr.shape != kp.shape[:2] + (3, 3) \
                or not (np.isfinite(kp).all() and np.isfinite(kr).all()):
            raise ValueError(f"kinematic poses must be finite ({steps + 1}, K, 3) positions and ({steps + 1}, K, 3, 3)"
                             f" rotations, got {kp.shape} and {kr.shape}")
        kinematic, nk = Kinematic(kp, kr), kp.shape[1]
    check_joints(joints, nb, nk)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if (norm < 1e-12).any():
        raise ValueError("zero quaternion: it describes no rotation")
    q /= norm
    contacts = None
    links = []
    if faces is not None:
        if len(faces) != nb:
            raise ValueError(f"faces must list the triangles of each of the {nb} bodies, got {len(faces)}")
        faces = [np.asarray(f, dtype=np.float64) for f in faces]
        for b, f in enumerate(faces):
            if f.ndim != 3 or f.shape[1:] != (3, 3) or not len(f) or not np.isfinite(f).all():
                raise ValueError(f"the faces of body {b} must be finite (F, 3, 3) triangles, got shape {f.shape}")
        jointed = {frozenset((j.parent, j.child)) for j in joints}
        links = [(a, b) for a in range(nb) for b in range(nb) if a != b and frozenset((a, b)) not in jointed]
    if surfaces is None and links:
        surfaces = Surfaces(None, None)
    if surfaces is not None and (surfaces.ground is not None or surfaces.triangles is not None or links):
        if hull is None:
            raise ValueError("colliding bodies need their vertices (hull)")
        e, mu = collide.contact_settings(nb, restitution, friction)
        ground = surfaces.ground
        if ground is not None and not math.isfinite(float(ground)):
            raise ValueError(f"the ground height must be finite, got {ground!r}")
        tris = surfaces.triangles
        if tris is not None:
            tris = np.asarray(tris, dtype=np.float64)
            tris = tris[None] if tris.ndim == 3 else tris
            if tris.ndim != 4 or tris.shape[2:] != (3, 3) or len(tris) not in (1, steps + 1) or not tris.shape[1] \
                    or not np.isfinite(tris).all():
                raise ValueError(f"triangles must be finite (T, 3, 3) or ({steps + 1}, T, 3, 3), got {np.shape(tris)}")
        contacts = joint_contact.ContactRows(joint_contact.check_hull(hull, nb),
                                             Surfaces(None if ground is None else float(ground), tris), e, mu, h, g,
                                             faces, links)
    system = _System(joints, nb, kinematic, h, contacts)
    r = _matrix(q)
    m = np.einsum("bji,bj->bi", r, w) * moments  # body-frame angular momentum
    scale = max(1.0, float(np.abs(x).max()))
    solver = _Integrator(system, mass, moments, g, h, tolerance, max_iterations, scale, t0)
    st = _State(x, v, q, m)
    if system.limits:
        gl, _, _, coord = system.limit_rows(x, r, 0.0)
        system.ref[:] = coord
        beyond = int(np.argmax(gl))
        if gl[beyond] > solver.contact:
            k, _, bound = system.limits[beyond]
            raise ValueError(f"joint {k} starts beyond its {system.limit_name(beyond)} limit {bound:g} (at "
                             f"{coord[beyond]:g})")
    if contacts is not None:
        contacts.select(x, r, v, w, 0)
        depth, _ = contacts.deepest(x, r, 0.0)
        if depth > 1e-6 * (1.0 + float(contacts.reach.max())):  # float32 meshes placed on a floor: pushed out
            raise ValueError(f"a body starts {depth:.3g} behind a surface (the ground or a collider): move it out")
        contacts.clear()
    solver.settle(st, 0.0)

    out = Trajectory(t0 + h * np.arange(steps + 1), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)),
                     np.empty((steps + 1, nb, 4)), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)))
    run = JointRun(out, np.zeros(steps + 1), np.zeros(steps + 1, int), np.zeros(steps + 1), [],
                   np.zeros(steps + 1))
    nl = len(system.limits)

    def record(i: int, c: np.ndarray) -> None:
        rr = _matrix(st.q)
        out.centres[i], out.velocities[i], out.quats[i] = st.x, st.v, st.q
        out.omega[i] = np.einsum("bij,bj->bi", rr, st.m / moments)
        out.momentum[i] = np.einsum("bij,bj->bi", rr, st.m)
        run.residual[i] = float(np.abs(c).max()) if len(c) else 0.0
        if system.limits:
            run.overshoot[i] = max(0.0, float(system.limit_rows(st.x, rr, float(i))[0][:nl].max()))
        if contacts is not None:
            run.penetration[i] = contacts.deepest(st.x, rr, float(i))[0]

    record(0, system.evaluate(st.x, r, 0.0)[0])
    for i in range(steps):
        if contacts is None:
            st, c, its = solver.advance(st, i)
        else:
            st, c, its = _contact_step(solver, contacts, st, i)
        run.iterations[i + 1] = its
        if not (np.isfinite(st.x).all() and np.isfinite(st.q).all()):
            raise ValueError(f"the jointed run diverged at t = {t0 + (i + 1) * h:.6g} s")
        record(i + 1, c)
        step(i + 1)
    run.events, run.impacts = solver.events, solver.impacts
    return run


def _contact_step(solver: _Integrator, contacts: joint_contact.ContactRows, st: _State,
                  i: int) -> tuple[_State, np.ndarray, int]:
    """One step with contacts: the rows of the vertices (and feature pairs) that can reach a surface, the step, and
    again with those that still end it behind a surface among the rows (at most three times)."""
    sys = solver.sys
    r = _matrix(st.q)
    omega = np.einsum("bij,bj->bi", r, st.m / solver.moments)
    extra: set = set()
    ref, events, impacts = sys.ref.copy(), len(solver.events), len(solver.impacts)
    for _ in range(3):
        contacts.select(st.x, r, st.v, omega, i, sorted(extra))
        new, c, its = solver.advance(st, i)
        _, behind = contacts.deepest(new.x, _matrix(new.q), float(i + 1))
        missing = set(behind) - contacts.keys
        if not missing:
            break
        extra |= missing
        sys.ref[:] = ref
        del solver.events[events:], solver.impacts[impacts:]
    return new, c, its


def energy(mass: np.ndarray, moments: np.ndarray, trajectory: Trajectory,
           gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> np.ndarray:
    """Total energy per sample (kinetic, rotational and gravity's potential −m·g·x) of a run's bodies."""
    t = trajectory
    wb = np.einsum("tbji,tbj->tbi", np.stack([_matrix(qq) for qq in t.quats]), t.omega)
    kinetic = 0.5 * (np.asarray(mass) * (t.velocities ** 2).sum(axis=2) + (np.asarray(moments) * wb * wb).sum(axis=2))
    return (kinetic - np.asarray(mass) * np.einsum("tbi,i->tb", t.centres, np.asarray(gravity, float))).sum(axis=1)
