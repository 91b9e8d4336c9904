#!/usr/bin/env bash
# Create (once) the pinned virtual environments: .venv (bpy 5.0.1, Python 3.11) and, on request,
# --bpy45: .venv-bpy45 (bpy 4.5 LTS, Python 3.11), --bpy52: .venv-bpy52 (bpy 5.2 LTS, Python 3.13, about 1.3 GB).
# A venv is rebuilt when its requirements file changes. A Python that is missing is an error, never a skip.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {  # find_python MAJOR.MINOR: print a Python of that version (PATH first, then pyenv's)
  local want="$1" candidate
  for candidate in "python$want" python3 python "$HOME"/.pyenv/versions/"$want"*/bin/"python$want"; do
    if command -v "$candidate" >/dev/null 2>&1 &&
       "$candidate" -c "import sys; sys.exit('%d.%d' % sys.version_info[:2] != '$want')" 2>/dev/null; then
      command -v "$candidate"; return 0
    fi
  done
  echo "setup: FAILED: the bpy wheel of this stage needs Python $want; none found (tried python$want," \
       "python3, python on PATH and ~/.pyenv/versions/$want*). Install one, e.g. 'pyenv install $want'" \
       "or your system's python$want package with its venv module." >&2
  return 1
}

make_venv() {  # make_venv DIR REQUIREMENTS PYTHON_VERSION
  local dir="$1" req="$2" stamp="$1/.keyanim-requirements" python
  if [ -x "$dir/bin/python" ] && [ -f "$stamp" ] && cmp -s "$req" "$stamp"; then return 0; fi
  python="$(find_python "$3")"
  echo "setup: creating $dir from $req with $python" >&2
  rm -rf "$dir"
  "$python" -m venv "$dir"
  "$dir/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  cp "$req" "$stamp"
}

make_venv .venv requirements/bpy50.txt 3.11
for option in "$@"; do
  case "$option" in
    --bpy45) make_venv .venv-bpy45 requirements/bpy45.txt 3.11 ;;
    --bpy52) make_venv .venv-bpy52 requirements/bpy52.txt 3.13 ;;
    *) echo "setup: unknown option $option (known: --bpy45 --bpy52)" >&2; exit 2 ;;
  esac
done
