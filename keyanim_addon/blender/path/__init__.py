"""Keyed paths in Blender (course sections 3 and 4): the channels of a vector property and their backups
(``channels``), Follow Path riders (``follow``, ``rider``) and the retime written on a curve's Evaluation Time
(``curve``)."""
