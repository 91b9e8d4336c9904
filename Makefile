# Shortcuts for developers; the README's two commands (tools/demo.sh, tools/test.sh) need no make.
PY := .venv/bin/python

.PHONY: env build demo test test-core test-bpy test-45 test-43 bench

env:
	bash tools/setup_env.sh --bpy45

build: env
	$(PY) scripts/build.py

demo:
	bash tools/demo.sh

test:
	bash tools/test.sh

test-core: env
	$(PY) -m pytest -p no:pytest-blender tests/core

test-bpy: build
	$(PY) -m pytest -p no:pytest-blender tests/blender

test-45: build
	.venv-bpy45/bin/python -m pytest tests/blender

test-43: build
	mkdir -p build/user-43 && BLENDER_USER_RESOURCES=$(CURDIR)/build/user-43 \
	  $(PY) -m pytest -W ignore::DeprecationWarning --blender-executable "$$(bash ../shared/tools/debian-blender path)" tests/blender

bench: env
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done
