"""Kinematics and skinning (course section 7): Denavit-Hartenberg chains, forward kinematics, damped
least-squares IK, and envelope skinning with linear blend skinning.

Modules:
- ``dh``: Denavit-Hartenberg kinematic chains: forward kinematics over many poses, damped least-squares IK. Public:
  DHChain, dh_matrix, forward, end_position, jacobian, IKResult, orthonormalize, rotation_vector, solve_ik, bake_ik,
  BoneLayout, bone_layout, joint_keys.
- ``skinning``: Envelope skinning: weights from the distance of each vertex to each bone segment, and linear blend
  skinning. Public: segment_distance, envelope_weights, nearest_bone_weights, normalize, linear_blend_skin.
"""
