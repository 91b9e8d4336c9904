"""The maths of KeyAnim: numpy only, never bpy, vectorised over frames, vertices and pixels; bad input raises
ValueError with the reason. One sub-package per course topic, in the course's order:

| package | course section |
|---|---|
| ``morph`` | 1. image morphing |
| ``kinegraph`` | 2. kinegraphs |
| ``path`` | 3. parametric keyframing, 4. arc length |
| ``typed`` | 3. interpolation suited to the parameter's type (colours in a perceptual model) |
| ``rotation`` | 5. rotations |
| ``constraints`` | 6. constraints |
| ``kinematics`` | 7. kinematics and skinning |
| ``dynamics`` | 8. dynamics, 9. soft objects |
| ``deform`` | 10. Barr's deformations, 11. FFD and EFFD, 12. animating deformations |
| ``common`` | shared by several topics (Hermite fitting, colour transfer) |

Each package's ``__init__`` names its section and lists its modules and their public functions.
"""
