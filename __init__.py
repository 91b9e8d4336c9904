"""KeyAnim: the keyframing techniques of a computer-animation course, as native Blender data.

register() and unregister() wire the parts together in `_MODULES` order (and unwire in reverse);
each part registers its own classes, properties and menu entries and removes them again.
"""

from .keyanim_addon import api, props, ui

VERSION = (0, 1, 0)

_MODULES = (
    props,
    ui,
    api,
)


def register() -> None:
    for module in _MODULES:
        module.register()


def unregister() -> None:
    for module in reversed(_MODULES):
        module.unregister()
