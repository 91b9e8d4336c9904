"""Reading and writing Blender data, per course topic (node groups, rigs, keys), never maths the core has.

Shared by every topic: ``compat`` (every Blender 4.3 / 4.4+ / 5.x difference, the only module that checks
``bpy.app.version``), ``keys`` (F-curve keys in bulk, exact Bézier segments, backups), ``nodetree`` (building
geometry-node groups). Per topic: ``morph/``, ``kinegraph``, ``path/``, ``rotation``, ``kinematics``,
``dynamics/``, ``deform/``.
"""
