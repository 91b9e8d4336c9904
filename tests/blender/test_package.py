"""The extension zip that tools/test.sh installs holds the extension only: no checkout tooling, test
or demo output. scripts/ stays out too: its scripts load KeyAnim from the checkout (scripts/_runner.py),
which is where the docs run them. The manifest's paths_exclude_pattern replaces Blender's defaults."""

from __future__ import annotations

import zipfile

from .conftest import _zip_path

#: top-level folders of the checkout a user of the extension needs none of
NOT_SHIPPED = ("tests", "tools", "requirements", "out", "build", "dist", "benchmarks", "docs", "scripts")
#: what Blender needs to register the extension
SHIPPED = ("blender_manifest.toml", "__init__.py", "keyanim_addon/__init__.py", "operators/__init__.py")


def _names() -> list[str]:
    with zipfile.ZipFile(_zip_path()) as archive:
        return archive.namelist()


def test_zip_ships_no_checkout_folders() -> None:
    names = _names()
    found = sorted({n.split("/")[0] for n in names if "/" in n and n.split("/")[0] in NOT_SHIPPED})
    assert not found, f"{_zip_path().name} ships {found}: add them to paths_exclude_pattern"
    stray = [n for n in names if "__pycache__/" in n or n.endswith((".pyc", ".blend1", ".zip"))
             or any(part.startswith(".") for part in n.split("/"))]
    assert not stray, f"{_zip_path().name} ships caches, backups or hidden files: {stray[:10]}"


def test_zip_ships_the_extension() -> None:
    names = set(_names())
    missing = [n for n in SHIPPED if n not in names]
    assert not missing, f"{_zip_path().name} lacks {missing}"
    assert any(n.startswith("keyanim_addon/blender/") and n.endswith(".py") for n in names)
