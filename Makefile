# Shortcuts for developers; the README's two commands (tools/demo.sh, tools/test.sh) need no make.
PY := .venv/bin/python

.PHONY: env build demo test test-core test-bpy test-45 test-43 bench screenshots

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

# The docs' UI pictures (docs/img/ui_*.png): Blender 4.3's GUI under Xvfb in the Debian chroot
# (root needed; see tools/screenshots.py). Look at every picture before committing it.
CHROOT := /var/cache/debian-blender/trixie
screenshots: env
	bash ../shared/tools/debian-blender path >/dev/null
	chroot $(CHROOT) /bin/bash -c 'command -v xvfb-run >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends xvfb xauth x11-apps mesa-utils libgl1-mesa-dri >/dev/null'
	mkdir -p $(CHROOT)$(CURDIR) && (mountpoint -q $(CHROOT)$(CURDIR) || mount --bind $(CURDIR) $(CHROOT)$(CURDIR))
	$(PY) scripts/build.py --output-dir build/dist-shot
	chroot $(CHROOT) /bin/bash -c 'cd $(CURDIR) && export BLENDER_USER_RESOURCES=$$PWD/build/u-shot && \
	  blender -b --command extension install-file -r user_default --enable build/dist-shot/keyanim-*.zip && \
	  xvfb-run -a -s "-screen 0 1600x1000x24" blender --enable-event-simulate --python tools/screenshots.py -- --output docs/img'
