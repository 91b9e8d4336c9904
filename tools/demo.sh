#!/usr/bin/env bash
# Set up (once) and run the KeyAnim demo: builds the scene from every feature, renders it, saves the .blend.
#   bash tools/demo.sh [OUTPUT_DIR]        (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup_env.sh
exec .venv/bin/python scripts/demo.py --output "${1:-out/demo}"
