# CCR workspace. The two commands: `make demo` (the main job) and `make test`.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python

# The main job: change this one line to change what `make demo` runs.
# The paper's study (Section V, Table III) over the ROS graph: both scenarios, the adaptive,
# nominal, baseline and oracle controllers, 20 s each on the rig's graph with the simulated
# plant, recorded to MCAP and analysed from the bags; tables, figures and bags in DEMO_OUT.
DEMO_OUT ?= runs/demo
DEMO_CMD = $(VENV)/bin/ccr-experiment --scenario regulation --controller all --duration 20 \
	--quiet --out $(DEMO_OUT) \
	&& $(VENV)/bin/ccr-experiment --scenario tracking --controller all --duration 20 \
	--quiet --out $(DEMO_OUT)
# The same study offline (ccr-simulate: the paper's loop in one process, about 30 s).
DEMO_OFFLINE_CMD = $(VENV)/bin/ccr-simulate --scenario regulation --controller all \
	&& $(VENV)/bin/ccr-simulate --scenario tracking --controller all

# A ROS-wheel guard variable inherited from another venv's Python would keep this
# venv's interpreter from setting its own library path.
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE

.PHONY: setup demo demo-offline test lint pytest params clean

setup:
	@bash scripts/setup.sh

demo: setup
	@start=$$(date +%s); $(DEMO_CMD); rc=$$?; \
	  echo "make demo: $$(( $$(date +%s) - start )) s wall; results in $(DEMO_OUT)/"; exit $$rc

demo-offline: setup
	$(DEMO_OFFLINE_CMD)

# Lint and tests both run (so one CI log shows every problem); either failing fails.
test: setup
	@rc=0; \
	  $(MAKE) --no-print-directory lint || rc=1; \
	  $(MAKE) --no-print-directory pytest || rc=1; \
	  exit $$rc

lint:
	$(VENV)/bin/ruff check src tests scripts studies conftest.py

# pytest exits 5 when it collects no test; that must fail too (and it does: any
# non-zero status fails the recipe), with a message saying why.
pytest:
	@$(PY) -m pytest tests $(wildcard src/*/test); rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; fi; \
	  exit $$rc

# The shipped parameter files (src/*/config/*.yaml) and docs/parameters.md, written from the
# nodes' schemas (scripts/params.py): run after adding or changing a parameter.
params:
	$(PY) scripts/params.py

# The studies (studies/, not installed with the packages), run from the repository root:
# the speed of each part, the gain study, then the side-by-side with PyElastica, whose
# extras go into the same venv (a few minutes: PyElastica steps below 1 us).
# `make bench STUDIES=gain_stability` runs a subset.
STUDIES ?= bench_controller bench_sim bench_lockstep bench_model_source bench_driver bench_recorder \
	gain_stability bench_elastica adaptive_study

.PHONY: bench
bench: setup
	@# under set-up's lock: a concurrent `make setup` must not pip-install into .venv meanwhile
	lock=$$(command -v flock >/dev/null && echo "flock .setup.lock"); \
	  $$lock $(PY) -m pip install -q -r requirements-bench.txt
	@rc=0; for study in $(STUDIES); do \
	  echo "== python -m studies.$$study"; \
	  $(PY) -m studies.$$study || rc=1; \
	done; exit $$rc

clean:
	rm -rf $(VENV) build install log
