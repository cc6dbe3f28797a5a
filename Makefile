# The open DEM study package for seed machinery: one target per experiment.
# Every target calls `setup` first (idempotent, seconds when installed).
PY      := .venv/bin/python
PYTEST  := .venv/bin/pytest
FIDELITY ?= smoke
JOBS    ?= 1

.PHONY: setup test test-fast demo geometry angle lift clean help

help:
	@echo "make demo      - the main job on embedded defaults (results/demo/)"
	@echo "make test      - the test suite (drives real YADE at smoke fidelity)"
	@echo "make geometry  - seed meshes, sphere packings, clump templates, fidelity report (geometry/)"
	@echo "make angle PILE=pile.csv - both repose-angle estimators on any saved pile"
	@echo "make lift [FIDELITY=quick FILLS=3 PARAMS=p.json] - one cylinder lift setting, several fills"

setup:
	@./scripts/setup.sh

test: setup
	$(PYTEST) -q tests

# analysis-only tests (no YADE runs), for quick iteration
test-fast: setup
	$(PYTEST) -q tests -m "not yade"

geometry: setup
	$(PY) -m seeddem.cli_geometry build --out geometry

angle: setup
	@test -n "$(PILE)" || { echo "usage: make angle PILE=path/to/pile.csv [OUT=dir]"; exit 2; }
	$(PY) -m seeddem.angle_cli $(PILE) --out $(or $(OUT),$(dir $(PILE))angle)

FILLS ?= 3
lift: setup
	$(PY) -m seeddem.lift --fidelity $(FIDELITY) --fills $(FILLS) --jobs $(JOBS) $(if $(PARAMS),--params $(PARAMS)) $(if $(OUT),--out $(OUT))

demo: setup
	$(PY) -m seeddem.demo --out results/demo

clean:
	rm -rf results/demo .pytest_cache
