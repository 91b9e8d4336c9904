#!/usr/bin/env bash
# Set up (once) and run the KeyAnim demo: builds the scene from every feature, renders it, saves the .blend.
#   bash tools/demo.sh [OUTPUT_DIR]                    with the bpy 5.0.1 wheel (default OUTPUT_DIR: out/demo);
#                                                      the .blend opens in Blender 5.0 and later
#   bash tools/demo.sh --blender BLENDER [OUTPUT_DIR]  with that Blender executable (e.g. 4.3 or 4.5), whose
#                                                      version then opens the .blend (a Blender opens only files
#                                                      saved by its own or an older version)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--blender" ]; then
  [ -n "${2:-}" ] || { echo "usage: bash tools/demo.sh --blender BLENDER [OUTPUT_DIR]" >&2; exit 2; }
  blender="$2"; shift 2
  exec "$blender" -b --python-exit-code 1 -P scripts/demo.py -- --output "${1:-out/demo}"
fi
bash tools/setup_env.sh
exec .venv/bin/python scripts/demo.py --output "${1:-out/demo}"
