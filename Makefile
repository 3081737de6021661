# The two commands of the README: `make demo` and `make test` (both set everything up first).
SHELL := /bin/bash
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
VENV := .venv

.PHONY: setup demo test test-fast lint bench results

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
	for b in benchmarks/*.py; do [ "$$b" = benchmarks/timing.py ] && continue; echo "== $$b"; $(VENV)/bin/python $$b --quick || exit 1; done

# The README's results: every suite with the three methods into out/results (resumable: run
# again after an interruption), archived into docs/results (gzipped records + eval_info.json),
# then the summary table written into README.md (a partial re-measurement archived beside the
# suites, e.g. one policy's, is superseded and removed). About 3 h on 2 cores (the heatmap alone: table1 2 min, table2 4, random 17, hard 46); a smaller run:
# `make results RANDOM_COUNT=60 HARD_COUNT=60` (raise the counts later: finished trials are kept).
RUNS := out/results
SUITES := table1 table2 random hard
RANDOM_COUNT ?= 200
HARD_COUNT ?= 200
results: setup
	$(VENV)/bin/cableroute eval table1 --out $(RUNS)/table1
	$(VENV)/bin/cableroute eval table2 --policy heatmap,regression,rule --out $(RUNS)/table2
	$(VENV)/bin/cableroute eval random --count $(RANDOM_COUNT) --out $(RUNS)/random
	$(VENV)/bin/cableroute eval hard --count $(HARD_COUNT) --out $(RUNS)/hard
	for d in docs/results/*/; do case " $(SUITES) " in *" $$(basename $$d) "*) ;; *) rm -rf $$d;; esac; done
	for s in $(SUITES); do mkdir -p docs/results/$$s && rm -f docs/results/$$s/results.jsonl* && \
	  gzip -9c $(RUNS)/$$s/results.jsonl > docs/results/$$s/results.jsonl.gz && \
	  cp $(RUNS)/$$s/eval_info.json docs/results/$$s/; done
	$(VENV)/bin/cableroute report --summary $(addprefix docs/results/,$(SUITES)) --readme README.md
