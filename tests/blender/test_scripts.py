"""Scripts run the same under a Blender executable (`blender -b -P script -- ARGS`) and the bpy wheel
(`python script ARGS`): argparse on their own arguments, non-zero exit with a message on bad ones."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

from .conftest import ROOT


def _command(script: str, *args: str) -> list[str]:
    """How a user would run `script` with `args` in this Blender: executable with -P, or python."""
    path = str(ROOT / "scripts" / script)
    binary = bpy.app.binary_path
    if binary and "python" not in Path(binary).name:
        return [binary, "-b", "--factory-startup", "-P", path, "--", *args]
    return [sys.executable, path, *args]


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    return subprocess.run(_command(script, *args), capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)


def test_bad_argument_fails_with_message():
    result = _run("demo.py", "--no-such-option")
    assert result.returncode == 2, result.stdout + result.stderr
    assert "unrecognized arguments: --no-such-option" in result.stderr


def test_bad_value_fails_with_reason():
    result = _run("demo.py", "--parts", "nonsense")
    assert result.returncode == 2, result.stdout + result.stderr
    assert "unknown demo parts ['nonsense']" in result.stderr


def test_help_exits_zero():
    result = _run("demo.py", "--help")
    assert result.returncode == 0, result.stderr
    assert "--output" in result.stdout


def test_demo_writes_blend_and_picture(tmp_path):
    result = _run("demo.py", "--output", str(tmp_path), "--parts", "stage", "--samples", "1")
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert (tmp_path / "keyanim_demo.blend").stat().st_size > 0
    assert (tmp_path / "demo.png").stat().st_size > 0
    assert f"demo: wrote {tmp_path / 'keyanim_demo.blend'}" in result.stdout
    major, minor = bpy.app.version[:2]
    assert f"saved by Blender {major}.{minor}: it opens in Blender {major}.{minor} and later" in result.stdout


@pytest.mark.skipif(not bpy.app.binary_path, reason="needs a Blender executable (runs in the Blender 4.3 stage)")
def test_demo_built_with_a_blender_opens_in_it(tmp_path):
    """tools/demo.sh --blender builds the .blend with that executable, which then opens it (a 5.x-saved demo is
    refused by 4.x as 'from a newer version of Blender')."""
    out = tmp_path / "demo"
    built = subprocess.run(["bash", str(ROOT / "tools" / "demo.sh"), "--blender", bpy.app.binary_path, str(out)],
                           capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    check = ("import bpy, sys; sys.exit(0 if bpy.data.version[:2] == bpy.app.version[:2] and "
             "len(bpy.data.objects) > 10 else 3)")
    opened = subprocess.run([bpy.app.binary_path, "-b", str(out / "keyanim_demo.blend"), "--python-exit-code", "1",
                             "--python-expr", check], capture_output=True, text=True, timeout=300)
    assert opened.returncode == 0, opened.stdout[-3000:] + opened.stderr[-3000:]
    assert "newer version" not in opened.stdout + opened.stderr
