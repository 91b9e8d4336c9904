"""Dynamics in Blender (course sections 8 and 9): squash and stretch along the motion (``squash``) and its
"KeyAnim Squash" geometry-nodes modifier (``squash_nodes``)."""
