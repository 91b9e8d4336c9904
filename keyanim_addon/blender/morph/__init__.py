"""Image morphs in Blender (course section 1): the compositor node groups (``nodes``, and the field computed in
nodes on 5.x, ``field``), the rigs the animator edits (``rig``), the keys on a morph node's inputs (``timing``) and a
timed compositor frame for the benchmark (``bench``)."""
