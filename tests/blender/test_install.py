"""The README's headless install, run as written: a later `blender -b` has KeyAnim enabled without being told."""

from __future__ import annotations

import os
import re
import shlex
import subprocess

import bpy
import pytest

from .conftest import ROOT, _zip_path

CHECK = ("import addon_utils, bpy, sys; loaded, enabled = addon_utils.check('bl_ext.user_default.keyanim'); "
         "sys.exit(0 if enabled and hasattr(bpy.types, 'KEYANIM_OT_add_dh_chain') else 3)")


def _readme_install_command() -> list[str]:
    """The README's headless install command, split as a shell would."""
    text = (ROOT / "README.md").read_text()
    line = re.search(r"^blender -b --command extension install-file .*$", text, re.M)
    assert line, "the README has no headless install command"
    return shlex.split(line.group(0))


def test_readme_names_the_zip_it_installs():
    assert _readme_install_command()[-1].endswith(".zip")


@pytest.mark.skipif(not bpy.app.binary_path, reason="needs a Blender executable (runs in the Blender 4.3 stage)")
def test_headless_install_is_remembered_by_the_next_run(tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    command = _readme_install_command()
    command[0], command[-1] = bpy.app.binary_path, str(_zip_path())
    installed = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert installed.returncode == 0, installed.stdout + installed.stderr
    later = subprocess.run([bpy.app.binary_path, "-b", "--python-exit-code", "1", "--python-expr", CHECK], env=env,
                           capture_output=True, text=True, timeout=300)
    assert later.returncode == 0, later.stdout + later.stderr
    fresh = subprocess.run([bpy.app.binary_path, "-b", "--python-exit-code", "1", "--python-expr", CHECK],
                           env=dict(env, BLENDER_USER_RESOURCES=str(tmp_path / "other")), capture_output=True,
                           text=True, timeout=300)
    assert fresh.returncode == 3, "the check must fail where nothing was installed"
