# Two environments, one per Blender target:
#   .venv/b45  Python 3.11 + bpy 4.5 LTS + torch (CPU)  -> training and the torch backend
#   .venv/b53  Python 3.13 + bpy 5.3, numpy only        -> proves a stock Blender without torch works
SHELL := /bin/bash
PY311 ?= $(shell command -v python3.11 2>/dev/null || ls /root/.pyenv/versions/3.11*/bin/python3.11 2>/dev/null | head -n1)
PY313 ?= $(shell ls /root/.pyenv/versions/3.13*/bin/python3.13 2>/dev/null | head -n1 || command -v python3.13)
B45 := .venv/b45
B53 := .venv/b53
PYTEST_ARGS ?= -q
DEMO_SPEC ?= examples/demo.toml

.PHONY: all venv test lint test-b45 test-b53 demo extension bench bench-memory pose-check realism clean

all: test

$(B45)/.stamp: requirements/blender45-py311.txt pyproject.toml
	@test -n "$(PY311)" || { echo "python3.11 not found (set PY311=...)"; exit 1; }
	$(PY311) -m venv $(B45)
	$(B45)/bin/pip install -q -r requirements/blender45-py311.txt
	$(B45)/bin/pip install -q --no-deps -e .
	@touch $@

$(B53)/.stamp: requirements/blender53-py313.txt pyproject.toml
	@test -n "$(PY313)" || { echo "python3.13 not found (set PY313=...)"; exit 1; }
	$(PY313) -m venv $(B53)
	$(B53)/bin/pip install -q -r requirements/blender53-py313.txt
	$(B53)/bin/pip install -q --no-deps -e .
	@touch $@

venv: $(B45)/.stamp $(B53)/.stamp

lint: $(B45)/.stamp
	$(B45)/bin/ruff check .
	$(B45)/bin/ruff format --check .

test-b45: $(B45)/.stamp
	$(B45)/bin/python -m pytest $(PYTEST_ARGS)

test-b53: $(B53)/.stamp
	$(B53)/bin/python -m pytest $(PYTEST_ARGS)

test: lint test-b45 test-b53

extension: $(B53)/.stamp
	$(B53)/bin/python -m tools.build_extension --out dist

# a fresh folder each time: a data set of an older bundled model is not resumed into
demo: $(B53)/.stamp
	rm -rf out/demo
	$(B53)/bin/python -m kinetic_gan_addon.batch render $(DEMO_SPEC) --out out/demo

# Benchmarks print numbers and ratios; they are not part of `make test`.
bench: $(B45)/.stamp
	$(B45)/bin/python -m model_runtime.train.inference_bench
	$(B45)/bin/python -m model_runtime.train --bench
	$(B45)/bin/python -m rigs.bench
	$(B45)/bin/python -m kinetic_gan_addon.bench
	$(B45)/bin/python -m kinetic_gan_addon.batch bench

# Resident memory per clip over MEMORY_CLIPS small clips (16 frames at 64x48, one camera), in both
# Blender environments, for both built-in characters (about an hour on two cores).
MEMORY_CLIPS ?= 500
bench-memory: $(B45)/.stamp $(B53)/.stamp
	for env in $(B45) $(B53); do for kind in mannequin body; do \
	  $$env/bin/python -m kinetic_gan_addon.batch memory-bench --kind $$kind --clips $(MEMORY_CLIPS) \
	    || exit 1; \
	done; done

# MediaPipe Pose on a rendered data set: detection rate and keypoint distance to the labels.
# Its own environment (mediapipe pins numpy and protobuf); not part of `make test`.
MP := .venv/mp
POSE_SPEC ?= examples/pose_check.toml
POSE_OUT ?= out/pose-check
$(MP)/.stamp:
	@test -n "$(PY311)" || { echo "python3.11 not found (set PY311=...)"; exit 1; }
	$(PY311) -m venv $(MP)
	$(MP)/bin/pip install -q mediapipe==0.10.14
	@touch $@

pose-check: $(MP)/.stamp $(B53)/.stamp
	$(B53)/bin/python -m kinetic_gan_addon.batch render $(POSE_SPEC) --out $(POSE_OUT)
	$(MP)/bin/python -m tools.pose_check $(POSE_OUT) --json $(POSE_OUT)/pose_check.json

# The same plan rendered with the bundled model's motion and with real test windows of DATA
# (make one with `python -m model_runtime.data prepare`, docs/DATA.md), then MediaPipe on both:
# the body alone (real) against what users get (model). Not part of `make test`.
REALISM_DATA ?= data/cmu32.npz
REALISM_OUT ?= out/realism
realism: $(MP)/.stamp $(B53)/.stamp
	rm -rf $(REALISM_OUT)
	$(B53)/bin/python -m tools.realism --spec $(POSE_SPEC) --data $(REALISM_DATA) --out $(REALISM_OUT)
	$(MP)/bin/python -m tools.pose_check $(REALISM_OUT)/model --json $(REALISM_OUT)/model.json
	$(MP)/bin/python -m tools.pose_check $(REALISM_OUT)/real --json $(REALISM_OUT)/real.json

clean:
	rm -rf build dist out .pytest_cache
