"""Build dist/keyanim-<version>.zip with Blender's own extension tool and validate it.

Run with the Python that has the bpy wheel: `python scripts/build.py [--output-dir DIR]`.
blender_ext.py ships inside the wheel (bl_pkg/cli); it needs no running Blender.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _bpy_scripts_dir() -> Path:
    """The `scripts` folder of the installed bpy wheel, found without importing bpy."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("build: the bpy wheel is not installed in this Python (pip install bpy==5.0.1)")
    candidates = sorted(Path(spec.origin).parent.glob("*/scripts"))
    if not candidates:
        raise SystemExit(f"build: no scripts folder inside {Path(spec.origin).parent}")
    return candidates[-1]


def blender_ext() -> Path:
    """Path of Blender's extension command-line tool."""
    return _bpy_scripts_dir() / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def valid_tags() -> Path:
    """Path of Blender's list of valid extension tags."""
    return _bpy_scripts_dir() / "modules" / "_bpy_internal" / "extensions" / "tags.py"


def build(output_dir: Path) -> Path:
    """Validate the source, build the zip into `output_dir`, validate the zip; return its path."""
    tool, tags = str(blender_ext()), str(valid_tags())
    subprocess.run([sys.executable, tool, "validate", "--valid-tags", tags, str(ROOT)], check=True)
    output_dir.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [sys.executable, tool, "build", "--source-dir", str(ROOT), "--output-dir", str(output_dir),
         "--valid-tags", tags],
        check=True,
    )
    zips = sorted(output_dir.glob("keyanim-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        raise SystemExit(f"build: blender_ext.py wrote no keyanim-*.zip into {output_dir}")
    subprocess.run([sys.executable, tool, "validate", "--valid-tags", tags, str(zips[-1])], check=True)
    return zips[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    args = parser.parse_args(argv)
    try:
        path = build(args.output_dir)
    except subprocess.CalledProcessError as exc:
        print(f"build: {exc}", file=sys.stderr)
        return 1
    print(f"built {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
