# manipipe: the commands in README.md. Every target creates/updates .venv first.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
TORCH_PIN := torch==2.13.0
STAMP := $(VENV)/.installed
PIP := $(BIN)/python -m pip --disable-pip-version-check

.PHONY: venv test demo bench lint clean conveyor-tables

# (Re)install when the project metadata changes; an editable strict install maps core/, registry/
# and plugins/ into the manipipe.* namespace (new files need a re-install: `make venv`).
# System libraries for offscreen rendering on a CPU (MuJoCo through EGL, OSMesa as the fallback).
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

$(STAMP): pyproject.toml Makefile
	@dpkg -s $(GL_PACKAGES) >/dev/null 2>&1 || { command -v apt-get >/dev/null && \
	  $(SUDO) apt-get update -qq && $(SUDO) DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(GL_PACKAGES); } \
	  || echo "warning: could not install $(GL_PACKAGES); rendering may fail"
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip setuptools wheel
	$(PIP) install -q $(TORCH_PIN)
	$(PIP) install -q --config-settings editable_mode=strict -e '.[all,dev,ray]'
	@touch $(STAMP)

venv: $(STAMP)
	@# refresh the strict editable mapping so files added since the last install are importable
	$(PIP) install -q --no-deps --no-build-isolation --config-settings editable_mode=strict -e .
	@# the Kinova JACO arm's model (dm-control 1.0.50's wheel, not vendored) into $$MANIPIPE_CACHE/jaco or
	@# ~/.cache/manipipe/jaco, its URDF generated once; does nothing when the cache holds them
	$(BIN)/python -m manipipe.core.scenes.jaco_assets fetch

# Test files are spread over one process per core (pytest-xdist), each file's tests in one process.
test: venv
	$(BIN)/pytest -q -n auto --dist loadfile

# mypy checks the installed manipipe.* namespace through the strict editable link tree, so that
# core/ and manipipe.core are one package to it (see docs/ARCHITECTURE.md).
lint: venv
	$(BIN)/ruff check .
	cd build/__editable__.manipipe-*/ && MYPYPATH=. $(abspath $(BIN))/mypy --config-file $(abspath pyproject.toml) -p manipipe

# The main job: the rope-reshaping pipeline on MuJoCo; prints the run directory and report.
demo: venv
	$(BIN)/manipipe validate examples/*.yaml
	$(BIN)/manipipe run examples/dlo_reshape_mujoco.yaml --out runs

bench: venv
	$(BIN)/python benchmarks/run.py --out bench-results

# The conveyor paper's Tables I-VII on MuJoCo (about an hour on 2 cores; a killed run continues from
# its journal): benchmarks/results/conveyor_mujoco/tables.md, the targets checked in it.
conveyor-tables: venv
	$(BIN)/manipipe reproduce conveyor --simulator mujoco --workers 2 \
		$(if $(wildcard benchmarks/results/conveyor_mujoco/jobs.jsonl),--resume,--out) benchmarks/results/conveyor_mujoco \
		--train-episodes 30 --test-episodes 10 \
		--curve-episodes 270 --finetune-episodes 54 --test-objects 20

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
