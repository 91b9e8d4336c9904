"""Dynamics and soft objects (course sections 8 and 9): particles under forces and springs, and squash and
stretch that keeps the volume.

Modules:
- ``particles``: Particles under forces: gravity, point fields, drag, springs between particles and to a moving
  anchor. Public: gravity, point_field, drag, springs, combine, Plane, Impacts, integrate, steps_for, check_spring,
  follow_through, fit_trajectory, fit_with_breaks.
- ``squash``: Squash and stretch that keeps the volume (Disney): scale s along one axis, 1/√s across it. Public:
  axis_index, volume_scale, stretch_from_velocity, clamp_factor, volume_ratio, motion_directions, squash_along,
  stretch_from_speed.
- ``rigid``: Rigid bodies that rotate: mesh mass properties (signed tetrahedra, closed meshes only), torques,
  Euler's equations by the exact-axis splitting. Public: MassProperties, box_inertia, sphere_inertia,
  cylinder_inertia, check_closed, mesh_mass_properties, principal_axes, wrench, body_to_world, free_rotation,
  Trajectory, max_steps, simulate, kinetic_energy.
- ``fields``: Per-particle masses and charges under several fields, chunked pair forces, velocity Verlet.
  Public: per_particle, gravity, electric_field, point_charges, pair_chunk, pairwise, pair_energy, combine, verlet,
  as_accel.
- ``spring``: The spring follow-through of a piecewise-cubic anchor in closed form per piece (exact at velocity
  kinks). Public: Pieces, hermite_pieces, anchor_pieces, follow.
- ``collide``: Spheres against static or moving triangles: continuous detection, restitution, friction.
  Public: closest_points, sweep, candidate_pairs, Broadphase, Collisions, simulate.
- ``rigid_contact``: Free rigid bodies colliding with a ground and static or keyed triangles: time of impact by
  bisection, sequential impulses with restitution and Coulomb friction. Public: Surfaces, ContactRun,
  tri_distances, simulate.
- ``edge_contact``: The contacts of free bodies beyond their vertices (a body's edge on a collider's edge, a
  collider's vertex on a body's face) for ``rigid_contact``. Public: BodyFeatures, body_features,
  ColliderFeatures, collider_features, FeaturePairs, pairs, edge_distances, face_distances, min_signed.
- ``joints``: Rigid bodies linked by hinge, ball and slider joints (maximal coordinates, RATTLE): every joint held
  to 1e-12 at every step; hinge and slider limits, a ball's Euler-angle limits (middle angle within
  ±MIDDLE_LIMIT). Public: KINDS, MIDDLE_LIMIT, Joint, Kinematic, JointRun, check_limits, check_ball_limits,
  euler_reach, make_joint, check_joints, simulate, energy.
- ``joint_contact``: Contacts of jointed bodies with a ground, triangles and each other (links that are not joint
  partners) as one-sided rows of ``joints`` (restitution, Coulomb friction, static friction held at the position
  level). Public: check_hull, ContactRows, pgs.
- ``body_contact``: Free bodies colliding with each other and a ground (convex bodies, common steps, speculative
  vertex-face and edge-edge rows solved together by projected Gauss-Seidel: momentum kept, restitution, friction).
  Public: MAX_BODIES, MAX_FEATURES, Shape, shape, PairRun, simulate, meeting.
"""
