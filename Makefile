# The open DEM study package for seed machinery: one target per experiment.
# Every target calls `setup` first (idempotent, seconds when installed).
PY      := .venv/bin/python
PYTEST  := .venv/bin/pytest
FIDELITY ?= smoke
JOBS    ?= 1

.PHONY: setup test test-fast demo geometry clean help

help:
	@echo "make demo      - the main job on embedded defaults (results/demo/)"
	@echo "make test      - the test suite (drives real YADE at smoke fidelity)"
	@echo "make geometry  - seed meshes, sphere packings, clump templates, fidelity report (geometry/)"

setup:
	@./scripts/setup.sh

test: setup
	$(PYTEST) -q tests

# analysis-only tests (no YADE runs), for quick iteration
test-fast: setup
	$(PYTEST) -q tests -m "not yade"

geometry: setup
	$(PY) -m seeddem.cli_geometry build --out geometry

demo: setup
	$(PY) -m seeddem.demo --out results/demo

clean:
	rm -rf results/demo .pytest_cache
