"""KeyAnim: the keyframing techniques of a computer-animation course, as native Blender data.

register() and unregister() wire the parts together in `_MODULES` order (and unwire in reverse);
each part registers its own classes, properties and menu entries and removes them again.
"""

from .keyanim_addon import api, props, ui
from .keyanim_addon import ui_rotation
from .operators import rotation as op_rotation
from .keyanim_addon import ui_kinegraph
from .keyanim_addon.blender import kinegraph_stack
from .operators import kinegraph as op_kinegraph
from .operators import ffd as op_ffd
from .operators import deform as op_deform
from .operators import path as op_path
from .keyanim_addon import ui_path
from .operators import morph as op_morph
from .keyanim_addon import ui_morph
from .operators import rig_chain as op_rig_chain
from .operators import rig_motion as op_rig_motion
from .operators import rig_skin as op_rig_skin
from .operators import rig as op_rig

VERSION = (0, 1, 0)

_MODULES = (
    props,
    ui,
    api,
    op_rotation,
    ui_rotation,
    kinegraph_stack,
    op_kinegraph,
    ui_kinegraph,
    op_ffd,
    op_deform,
    op_path,
    ui_path,
    op_morph,
    ui_morph,
    op_rig_chain,
    op_rig_motion,
    op_rig_skin,
    op_rig,
)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
