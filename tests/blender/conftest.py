"""Install KeyAnim from the built zip (as a user does) into a throw-away user folder, and enable it.

The same file serves the bpy wheel (pytest imports it before bpy, so it can point
BLENDER_USER_RESOURCES at a temp dir first) and a real Blender under pytest-blender (the test
runner sets BLENDER_USER_RESOURCES and KEYANIM_ZIP before Blender starts).
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

if "bpy" not in sys.modules and not os.environ.get("BLENDER_USER_RESOURCES"):
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="keyanim-user-")

import bpy  # noqa: E402  (first: the wheel puts addon_utils on sys.path)
import addon_utils  # noqa: E402
import pytest  # noqa: E402

MODULE = "bl_ext.user_default.keyanim"


def _zip_path() -> Path:
    """The zip to install: $KEYANIM_ZIP (set by tools/test.sh), else a fresh build of this checkout."""
    env = os.environ.get("KEYANIM_ZIP")
    if env:
        return Path(env)
    if not bpy.app.binary_path:  # the bpy wheel: its Python can run Blender's extension builder
        out = ROOT / "build" / "dev-dist"
        subprocess.run([sys.executable, str(ROOT / "scripts" / "build.py"), "--output-dir", str(out)],
                       check=True, capture_output=True)
        os.environ["KEYANIM_ZIP"] = str(max(out.glob("keyanim-*.zip"), key=lambda p: p.stat().st_mtime))
        return Path(os.environ["KEYANIM_ZIP"])
    zips = sorted((ROOT / "dist").glob("keyanim-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        pytest.exit("no dist/keyanim-*.zip: build it first (.venv/bin/python scripts/build.py)", returncode=2)
    print(f"installing {zips[-1]} (a Blender executable cannot build it; set KEYANIM_ZIP to choose)")
    return zips[-1]


def module(name: str):
    """A module of the installed extension, e.g. module("keyanim_addon.core.kinegraph.graphs")."""
    return importlib.import_module(f"{MODULE}.{name}")


def point_object(name: str, points) -> bpy.types.Object:
    """A mesh object of loose vertices at `points` (N, 3), linked to the scene and made active."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, p)) for p in points], [], [])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    return obj


def share_action(twin: bpy.types.Object, obj: bpy.types.Object) -> bpy.types.Object:
    """Make `twin` play obj's action (and, on 4.4+, its slot): a second user of the same keys; twin."""
    twin.animation_data_create()
    twin.animation_data.action = obj.animation_data.action
    if getattr(obj.animation_data, "action_slot", None) is not None:
        twin.animation_data.action_slot = obj.animation_data.action_slot
    return twin


def armature_object(name: str, bones: list) -> bpy.types.Object:
    """An armature object `name` (and armature data of that name), linked to the scene and made active, with
    `bones` made in Edit Mode: (bone name, head, tail[, roll[, parent name]]), a bone with a parent connected
    to it. Back in Object Mode on return."""
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for bone_name, head, tail, *rest in bones:
        bone = data.edit_bones.new(bone_name)
        bone.head, bone.tail = head, tail
        if rest:
            bone.roll = rest[0]
        if len(rest) > 1:
            bone.parent, bone.use_connect = data.edit_bones[rest[1]], True
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def _raise(exc: BaseException) -> None:
    raise exc


def enable() -> object:
    """Enable the installed extension, re-raising any error its register() raises."""
    return addon_utils.enable(MODULE, default_set=True, handle_error=_raise)


def disable() -> None:
    addon_utils.disable(MODULE, default_set=True, handle_error=_raise)


def install() -> None:
    """Install the zip into the user_default repository and enable it, as Install from Disk does."""
    user = os.environ.get("BLENDER_USER_RESOURCES", "")
    if not user or not Path(bpy.utils.resource_path("USER")).resolve().is_relative_to(Path(user).resolve()):
        pytest.exit(f"refusing to install into the real user folder {bpy.utils.resource_path('USER')}: "
                    "set BLENDER_USER_RESOURCES to a temp dir", returncode=2)
    bpy.utils.user_resource("EXTENSIONS", path="user_default", create=True)
    result = bpy.ops.extensions.package_install_files(
        filepath=str(_zip_path()), repo="user_default", enable_on_install=True)
    if result != {"FINISHED"}:
        pytest.exit(f"installing {_zip_path()} failed: {result}", returncode=2)
    if MODULE not in sys.modules:
        enable()


def stale_files(zip_path: Path, installed: Path) -> list[str]:
    """The files of the zip that the installed extension folder lacks or holds with other bytes (a user folder
    reused from an earlier build would otherwise be tested in place of the zip)."""
    with zipfile.ZipFile(zip_path) as archive:
        return [name for name in archive.namelist() if not name.endswith("/") and (
            not (installed / name).is_file() or (installed / name).read_bytes() != archive.read(name))]


@pytest.fixture(scope="session")
def keyanim():
    """The enabled KeyAnim extension's API module (also `from bl_ext.user_default.keyanim import api`)."""
    if MODULE not in {mod.__name__ for mod in addon_utils.modules()} or MODULE not in sys.modules:
        install()
    else:
        installed = Path(sys.modules[MODULE].__file__).parent
        stale = stale_files(_zip_path(), installed)
        if stale:
            pytest.exit(f"{installed} holds another KeyAnim than {_zip_path()} ({len(stale)} files differ, e.g. "
                        f"{stale[0]}): run with a fresh BLENDER_USER_RESOURCES", returncode=2)
    return sys.modules[MODULE + ".keyanim_addon.api"]


@pytest.fixture
def clean_scene(keyanim):
    """An empty scene for each test (factory settings would unload the extension)."""
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.actions, bpy.data.node_groups,
                       bpy.data.curves, bpy.data.armatures, bpy.data.images, bpy.data.lattices):
        for item in list(collection):
            collection.remove(item)
    scene = bpy.context.scene
    # a morph sets the scene's range to its frames: put Blender's defaults back so that a test's
    # frame range does not depend on which tests ran before it
    scene.frame_start, scene.frame_end = 1, 250
    scene.frame_set(1)
    return scene


_EXIT = {}


def pytest_sessionfinish(session, exitstatus) -> None:
    """Remember the session's exit status for pytest_unconfigure."""
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config) -> None:
    """Under the bpy wheel, leave without the interpreter's teardown once pytest has written its
    reports: the bpy 4.5 wheel can hang there for good after renders (seen in a full run: all 352
    tests passed, then the process sat in the exit sequence), which would stall CI."""
    if bpy.app.binary_path or "status" not in _EXIT:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT["status"])
