"""The operators (``KEYANIM_OT_*``), one module or package per course topic: each validates its input, calls the
core and writes through ``keyanim_addon.blender``; panels and menus live in ``keyanim_addon.ui``. ``base`` holds
what they share: outcome reports, the progress indicator and the rig operators' base class."""
