"""KeyAnim's Python API for the console and for scripts: `import keyanim` once the extension is enabled.

Every function takes explicit arguments (object names or objects, data paths, indices, frames), needs no UI
context and runs the operator of the same name, so a script does what a click does. One module per course topic
(`common`, `kinegraph`, `path`, `rotation`, `deform`, `morph`, `kinematics`, `dynamics`); this package re-exports
them all, so `keyanim.<verb>` is the whole API. `register()` makes the package importable as `keyanim`.
"""

from __future__ import annotations

import sys

from .common import *  # noqa: F401,F403
from .kinegraph import *  # noqa: F401,F403
from .path import *  # noqa: F401,F403
from .typed import *  # noqa: F401,F403
from .rotation import *  # noqa: F401,F403
from .deform import *  # noqa: F401,F403
from .deform_quality import *  # noqa: F401,F403
from .morph import *  # noqa: F401,F403
from .constraints import *  # noqa: F401,F403
from .kinematics import *  # noqa: F401,F403
from .dynamics import *  # noqa: F401,F403
from .bodies import *  # noqa: F401,F403

ALIAS = "keyanim"


def register() -> None:
    """Make the API importable in the console and in scripts as `import keyanim`."""
    sys.modules[ALIAS] = sys.modules[__name__]


def unregister() -> None:
    """Drop the `keyanim` alias if it still points at this package."""
    if sys.modules.get(ALIAS) is sys.modules[__name__]:
        del sys.modules[ALIAS]
