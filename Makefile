# Exact Shadows: one command per job. Two Python columns, each in its own venv with the versions
# pinned in requirements.txt: py311 (.venv: numpy 1.26, bpy 5.0.1 = Blender 4.2-5.0) and
# py313 (.venv-py313: numpy 2.3, bpy 5.2.4 = Blender 5.1-5.2). `make test` runs both.
PY311 ?= $(shell scripts/find_python.sh 3.11)
PY313 ?= $(shell scripts/find_python.sh 3.13)
# demo, bench and extension run in one column: make demo COLUMN=py313 on a machine with 3.13 only
COLUMN ?= py311

VENV_py311 := .venv
VENV_py313 := .venv-py313
PY_py311 = $(PY311)
PY_py313 = $(PY313)
VPY = $(VENV_$(COLUMN))/bin/python
RUFF_PATHS := robust_skeleton operators ui scripts tests bench __init__.py

.PHONY: exactness fuzz test test-py311 test-py313 column-py311 column-py313 matrix-all matrix-py311 matrix-py313 \
	demo bench lint clean extension

# the venv of a column: $(VENV_<column>)/.installed
.venv/.installed: requirements.txt
	@scripts/make_venv.sh "$(PY311)" 3.11 .venv py311
.venv-py313/.installed: requirements.txt
	@scripts/make_venv.sh "$(PY313)" 3.13 .venv-py313 py313

## test: the whole matrix: lint and every test in both columns, then the cross-column tests
test: column-py311 column-py313 matrix-all

## test-py311 / test-py313: one column only (a machine with one Python): its tests, and the
## cross-column tests with that Python alone
test-py311: column-py311 matrix-py311
test-py313: column-py313 matrix-py313

column-py311: .venv/.installed
	$(VENV_py311)/bin/python -m ruff check $(RUFF_PATHS)
	$(VENV_py311)/bin/python -m pytest -m "not matrix"
column-py313: .venv-py313/.installed
	$(VENV_py313)/bin/python -m ruff check $(RUFF_PATHS)
	$(VENV_py313)/bin/python -m pytest -m "not matrix"

matrix-all: .venv/.installed .venv-py313/.installed
	EXACT_SHADOWS_PYTHONS="$(VENV_py311)/bin/python $(VENV_py313)/bin/python" \
		$(VENV_py311)/bin/python -m pytest -m matrix
matrix-py311: .venv/.installed
	EXACT_SHADOWS_PYTHONS="$(VENV_py311)/bin/python" $(VENV_py311)/bin/python -m pytest -m matrix
matrix-py313: .venv-py313/.installed
	EXACT_SHADOWS_PYTHONS="$(VENV_py313)/bin/python" $(VENV_py313)/bin/python -m pytest -m matrix

## fuzz: the exactness fuzzer at length (tests/test_fuzz.py; make test runs 60 + 20 examples of it):
## FUZZ_EXAMPLES scenes, FUZZ_RESPLITS re-splits and FUZZ_STUDIES sun studies (2-4 suns overlaid), shared
## by FUZZ_JOBS processes (seeds SEED, SEED+1, ...)
FUZZ_EXAMPLES ?= 5000
FUZZ_RESPLITS ?= 500
FUZZ_STUDIES ?= 500
FUZZ_JOBS ?= 2
FUZZ_SEED ?= $(shell date +%s)
fuzz: $(VENV_$(COLUMN))/.installed
	@echo "fuzz: $(FUZZ_EXAMPLES) scenes + $(FUZZ_RESPLITS) re-splits + $(FUZZ_STUDIES) studies in $(FUZZ_JOBS) processes, seeds $(FUZZ_SEED)+k (failing scenes also go to out/fuzz_failures/)"
	@mkdir -p out; pids=""; for k in $$(seq 0 $$(($(FUZZ_JOBS) - 1))); do \
		HYPOTHESIS_PROFILE=fuzz FUZZ_EXAMPLES=$$(($(FUZZ_EXAMPLES) / $(FUZZ_JOBS))) \
		FUZZ_RESPLITS=$$(($(FUZZ_RESPLITS) / $(FUZZ_JOBS))) FUZZ_STUDIES=$$(($(FUZZ_STUDIES) / $(FUZZ_JOBS))) \
		FUZZ_FAILURES=out/fuzz_failures \
		$(VPY) -m pytest -q tests/test_fuzz.py -k "scenes_are_exact or resplit or study" -p no:cacheprovider \
		--hypothesis-seed=$$(($(FUZZ_SEED) + k)) > out/fuzz_$$k.log 2>&1 & pids="$$pids $$!"; done; \
	fail=0; for p in $$pids; do wait $$p || fail=1; done; \
	for k in $$(seq 0 $$(($(FUZZ_JOBS) - 1))); do echo "seed $$(($(FUZZ_SEED) + k)):"; tail -3 out/fuzz_$$k.log; done; \
	exit $$fail

## demo: the main job, headless, on the built-in demo scene: out/demo.blend, out/demo.png, summary
demo: $(VENV_$(COLUMN))/.installed
	$(VPY) scripts/demo.py --out out

## bench: benchmark table (needs ../shared/meshes for the bunny field); make bench PROFILE=1 runs each
## row on one thread under cProfile and adds its top functions; BENCH="city room:point" picks rows
bench: $(VENV_$(COLUMN))/.installed
	$(VPY) bench/bench.py $(if $(PROFILE),--profile) $(BENCH)

## exactness: the oracle on real meshes sunk into a ground, low sun / oblique sun / lamp (needs ../shared/meshes)
exactness: $(VENV_$(COLUMN))/.installed
	$(VPY) bench/exactness_real.py

lint: $(VENV_$(COLUMN))/.installed
	$(VPY) -m ruff check $(RUFF_PATHS)

clean:
	rm -rf .venv .venv-py313 out .pytest_cache .hypothesis

## extension: per-platform zips in dist/ with the cp311 and cp313 wheels of embreex and manifold3d
extension: $(VENV_$(COLUMN))/.installed
	$(VPY) scripts/build_extension.py --wheels --out dist
