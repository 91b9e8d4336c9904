#!/usr/bin/env bash
# Create (once) the pinned virtual environments: .venv (bpy 5.0.1) and, with --bpy45, .venv-bpy45.
# A venv is rebuilt when its requirements file changes.
set -euo pipefail
cd "$(dirname "$0")/.."

python_311() {
  for candidate in python3.11 python3 python; do
    if command -v "$candidate" >/dev/null 2>&1 &&
       "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      echo "$candidate"; return 0
    fi
  done
  echo "setup: the bpy wheels need Python 3.11; none found on PATH" >&2
  return 1
}

make_venv() {  # make_venv DIR REQUIREMENTS
  local dir="$1" req="$2" stamp="$1/.keyanim-requirements"
  if [ -x "$dir/bin/python" ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then return 0; fi
  echo "setup: creating $dir from $req" >&2
  rm -rf "$dir"
  "$(python_311)" -m venv "$dir"
  "$dir/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  cp "$req" "$stamp"
}

make_venv .venv requirements/bpy50.txt
if [ "${1:-}" = "--bpy45" ]; then make_venv .venv-bpy45 requirements/bpy45.txt; fi
