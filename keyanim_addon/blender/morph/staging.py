"""All-or-nothing writes of a morph's baked files (Baked Warps, Baked Frames, Baked Maps).

A bake writes its numbered files into a staging folder inside the morph's folder and moves them over the earlier
bake only when every one is written, so a bake that fails part-way (a full disk, a refused path) leaves the folder
as it was: the earlier files byte for byte, no staging folder, and no morph folder if the bake made it.
"""
from __future__ import annotations

import contextlib
import os
import shutil
from typing import Iterator

STAGING = ".keyanim_baking"


@contextlib.contextmanager
def staged(directory: str) -> Iterator[str]:
    """Yield a staging folder to write a bake's files into; when the block ends without an error, move each of
    them into `directory` (replacing a file of the same name). On an error nothing in `directory` changes."""
    made = not os.path.isdir(directory)
    staging = os.path.join(directory, STAGING)
    try:
        shutil.rmtree(staging, ignore_errors=True)  # what a killed Blender left there is not this bake's
        os.makedirs(staging)
        yield staging
        for name in sorted(os.listdir(staging)):
            os.replace(os.path.join(staging, name), os.path.join(directory, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if made and os.path.isdir(directory) and not os.listdir(directory):
            os.rmdir(directory)
