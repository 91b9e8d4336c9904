"""Rotations for keyframing (course section 5): Euler orders, axis-angle, quaternions, interpolation.

Conventions follow Blender so values can be written to F-curves unchanged:
- quaternions are ``(w, x, y, z)`` (``rotation_quaternion``), Hamilton product, active rotation;
- Euler angles are stored per axis ``(x, y, z)`` (``rotation_euler``); the order names the axis
  applied first: order ``'ABC'`` means ``R = R_C · R_B · R_A`` ('XYZ' is ``Rz·Ry·Rx``; the course's
  roll → pitch → yaw is 'ZXY' = ``Ry·Rx·Rz``);
- axis-angle is ``(angle, x, y, z)`` (``rotation_axis_angle``).
Every function takes arrays with any leading shape and is vectorised over it.

The maths lives in one module per job; this module re-exports their public names so that
``from ..core import rotation`` and ``rotation.X`` keep working: rotation_checks (input checks),
quaternion (algebra, nlerp, slerp, squad), axis_angle (Rodrigues), euler (orders, filters, gimbal lock),
rotation_modes (Blender rotation-mode channels), rotation_interp (interpolation through keys),
rotation_keys (native keys and how Blender plays them), rotation_bezier (``fit_rotation``).
"""
from __future__ import annotations

from .axis_angle import axis_angle_filter, axis_angle_to_matrix, axis_angle_to_quat, quat_to_axis_angle, rodrigues
from .euler import (euler_compatible, euler_equivalent, euler_filter, euler_to_matrix, euler_to_quat, gimbal_closeness,
                    matrix_to_euler, near_gimbal_lock, quat_to_euler)
from .quaternion import (angular_speed, hemisphere_fix, matrix_to_quat, nlerp, quat_angle, quat_conj, quat_dot,
                         quat_exp, quat_log, quat_mul, quat_normalize, quat_to_matrix, slerp, squad, squad_controls)
from .rotation_bezier import ADAPTIVE_FROM, UNIFORM_CAP, channel_tolerance, fit_rotation
from .rotation_checks import EULER_ORDERS, AlphaFn, QuatFn, check_key_times, check_order
from .rotation_interp import (LINEAR_MODES, MODES, axis_angle_interpolator, euler_interpolator, interpolate,
                              interpolate_euler, interpolator, linear_keys, segment_parameter)
from .rotation_keys import (MIN_KEY_SPACING, ChannelKeys, evaluate_channel_keys, native_error, native_keys,
                            stepped_channels)
from .rotation_modes import (ROTATION_MODES, channel_count, check_rotation_mode, compatible_channels, equivalence_map,
                             from_mode, to_mode)
from .rotation_timing import Timing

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
