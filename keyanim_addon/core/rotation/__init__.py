"""Rotations for keyframing (course section 5): Euler orders, axis-angle, quaternions, interpolation.

Conventions follow Blender so values can be written to F-curves unchanged:
- quaternions are ``(w, x, y, z)`` (``rotation_quaternion``), Hamilton product, active rotation;
- Euler angles are stored per axis ``(x, y, z)`` (``rotation_euler``); the order names the axis
  applied first: order ``'ABC'`` means ``R = R_C · R_B · R_A`` ('XYZ' is ``Rz·Ry·Rx``; the course's
  roll → pitch → yaw is 'ZXY' = ``Ry·Rx·Rz``);
- axis-angle is ``(angle, x, y, z)`` (``rotation_axis_angle``).
Every function takes arrays with any leading shape and is vectorised over it.

The maths lives in one module per job; this package re-exports their public names so that
``from ..core import rotation`` and ``rotation.X`` work. Modules:
- ``axis_angle``: Axis-angle rotations ``(θ, x, y, z)`` as Blender's ``rotation_axis_angle``: Rodrigues,
  conversions, continuity. Public: rodrigues, axis_angle_to_matrix, axis_angle_to_quat, quat_to_axis_angle,
  axis_angle_filter.
- ``bezier``: Fewest Bézier keys of a rotation mode that keep the orientation within a bound (``fit_rotation``).
  Public: channel_tolerance, fit_rotation.
- ``checks``: Input checks and angle constants shared by the rotation modules (Euler, axis-angle, quaternion).
  Public: check_order, check_key_times.
- ``euler``: Euler angles ``(x, y, z)`` in Blender's six orders: conversions, equivalents, continuity, gimbal lock.
  Public: euler_to_quat, euler_to_matrix, matrix_to_euler, quat_to_euler, euler_equivalent, euler_compatible,
  euler_filter, gimbal_closeness, near_gimbal_lock.
- ``fit``: Fit rotation channels on every key interval at once with evenly spaced knots (vectorised over intervals).
  Public: UniformFit, Batch, batches, fit_uniform.
- ``interp``: Rotation interpolation through keys (EULER, AXIS_FIXED, AXIS_THEN_ANGLE, NLERP, SLERP, SQUAD) timed by
  kinegraphs. Public: segment_parameter, interpolator, axis_angle_interpolator, interpolate, euler_interpolator,
  interpolate_euler, linear_keys.
- ``keys``: Native keys of rotation channels: the key data, how Blender plays it, kinegraph-timed keys and their
  error. Public: ChannelKeys, evaluate_channel_keys, native_error, native_keys, stepped_channels.
- ``modes``: Blender rotation modes (QUATERNION, AXIS_ANGLE, the Euler orders): channels to and from orientations.
  Public: to_mode, from_mode, equivalence_map, check_rotation_mode, channel_count, compatible_channels.
- ``quaternion``: Quaternion algebra and interpolation: products, log/exp, angles, matrices, nlerp, slerp, squad.
  Public: quat_normalize, quat_mul, quat_conj, quat_dot, quat_log, quat_exp, quat_angle, hemisphere_fix,
  quat_to_matrix, matrix_to_quat, slerp, nlerp, squad_controls, squad, angular_speed.
- ``timing``: Kinegraph timings for rotation intervals: every kind of core.kinegraph, with ease durations in frames.
  Public: Timing.
"""
from __future__ import annotations

from .axis_angle import axis_angle_filter, axis_angle_to_matrix, axis_angle_to_quat, quat_to_axis_angle, rodrigues
from .euler import (euler_compatible, euler_equivalent, euler_filter, euler_to_matrix, euler_to_quat,
    gimbal_closeness, matrix_to_euler, near_gimbal_lock, quat_to_euler)
from .quaternion import (angular_speed, hemisphere_fix, matrix_to_quat, nlerp, quat_angle, quat_conj, quat_dot,
    quat_exp, quat_log, quat_mul, quat_normalize, quat_to_matrix, slerp, squad, squad_controls)
from .bezier import ADAPTIVE_FROM, UNIFORM_CAP, channel_tolerance, fit_rotation
from .checks import EULER_ORDERS, AlphaFn, QuatFn, check_key_times, check_order
from .interp import (LINEAR_MODES, MODES, axis_angle_interpolator, euler_interpolator, interpolate,
    interpolate_euler, interpolator, linear_keys, segment_parameter)
from .keys import MIN_KEY_SPACING, ChannelKeys, evaluate_channel_keys, native_error, native_keys, stepped_channels
from .modes import (ROTATION_MODES, channel_count, check_rotation_mode, compatible_channels, equivalence_map,
    from_mode, to_mode)
from .timing import Timing

__all__ = [
    "axis_angle_filter", "axis_angle_to_matrix", "axis_angle_to_quat", "quat_to_axis_angle", "rodrigues",
    "euler_compatible", "euler_equivalent", "euler_filter", "euler_to_matrix", "euler_to_quat", "gimbal_closeness",
    "matrix_to_euler", "near_gimbal_lock", "quat_to_euler", "angular_speed", "hemisphere_fix", "matrix_to_quat",
    "nlerp", "quat_angle", "quat_conj", "quat_dot", "quat_exp", "quat_log", "quat_mul", "quat_normalize",
    "quat_to_matrix", "slerp", "squad", "squad_controls", "ADAPTIVE_FROM", "UNIFORM_CAP", "channel_tolerance",
    "fit_rotation", "EULER_ORDERS", "AlphaFn", "QuatFn", "check_key_times", "check_order", "LINEAR_MODES", "MODES",
    "axis_angle_interpolator", "euler_interpolator", "interpolate", "interpolate_euler", "interpolator",
    "linear_keys", "segment_parameter", "MIN_KEY_SPACING", "ChannelKeys", "evaluate_channel_keys", "native_error",
    "native_keys", "stepped_channels", "ROTATION_MODES", "channel_count", "check_rotation_mode",
    "compatible_channels", "equivalence_map", "from_mode", "to_mode", "Timing",
]
