"""Deformers in Blender (course sections 10 to 12): the geometry-node groups of Barr's deformers (``barr``) and of
the FFD and EFFD with their mesh cages (``ffd``)."""
