# Exact Shadows: one command per job. Each creates .venv (Python 3.11) with the pinned versions.
PY ?= python3.11
VENV ?= .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test demo bench lint clean extension

$(STAMP): requirements.txt
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) on PATH (or make PY=/path/to/python3.11)"; exit 1; }
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -r requirements.txt
	touch $(STAMP)

## test: lint, then the whole test suite
test: $(STAMP)
	$(VPY) -m ruff check robust_skeleton operators ui scripts tests bench __init__.py
	$(VPY) -m pytest

## demo: the main job, headless, on the built-in demo scene: out/demo.blend, out/demo.png, summary
demo: $(STAMP)
	$(VPY) scripts/demo.py --out out

## bench: benchmark table (needs ../shared/meshes for the bunny field)
bench: $(STAMP)
	$(VPY) bench/bench.py

lint: $(STAMP)
	$(VPY) -m ruff check robust_skeleton operators ui scripts tests bench __init__.py

clean:
	rm -rf $(VENV) out .pytest_cache

## extension: per-platform zips in dist/ with the embreex and manifold3d wheels, built by blender_ext.py
extension: $(STAMP)
	$(VPY) scripts/build_extension.py --wheels --out dist
