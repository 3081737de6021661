# The two commands of the README: `make demo` and `make test` (both set everything up first).
SHELL := /bin/bash
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
VENV := .venv

.PHONY: setup demo test test-fast lint bench

setup:
	@bash scripts/setup.sh

demo: setup
	$(VENV)/bin/cableroute demo --out out/demo

test: setup
	$(VENV)/bin/pytest -q

test-fast: setup
	$(VENV)/bin/pytest -q -m "not slow"

lint: setup
	$(VENV)/bin/ruff check src tests benchmarks && $(VENV)/bin/ruff format --check src tests benchmarks

bench: setup
	for b in benchmarks/*.py; do echo "== $$b"; $(VENV)/bin/python $$b --quick || exit 1; done
