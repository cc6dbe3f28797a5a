# The open DEM study package for seed machinery: one target per experiment.
# Every target calls `setup` first (idempotent, seconds when installed).
PY      := .venv/bin/python
PYTEST  := .venv/bin/pytest
FIDELITY ?= smoke
JOBS    ?= 1

.PHONY: test-yade-quick profile-checkpoint lift-compare archive-export archive restore compare-calibrations adaptive fill-reuse fidelity-cost gap gap-archive gap-synth gap-validate metering metering-l4 metering-supplementary metering-speed metering-geometry status bench-runner check-input study setup test test-fast demo geometry angle lift lift-trend bench clean help pb steepest bbd optimize validate calibration

help:
	@echo "make demo      - the main job on embedded defaults (results/demo/)"
	@echo "make test-fast / test-yade-quick - analysis tests only / real-YADE tests without the slow ones"
	@echo "make test      - the test suite (drives real YADE at smoke fidelity; analysis tests under 2 numeric kernels)"
	@echo "make geometry  - seed meshes, sphere packings, clump templates, fidelity report (geometry/)"
	@echo "make angle PILE=pile.csv - both repose-angle estimators on any saved pile"
	@echo "make lift [FIDELITY=quick FILLS=3 PARAMS=p.json CARD=material_card.json] - one cylinder lift setting, several fills"
	@echo "make lift-compare A=dir B=dir [OUT=dir LABELS=a,b] - two lift settings side by side, paired by fill seed"
	@echo "make pb|steepest|bbd|optimize|validate [FIDELITY=smoke|quick|paper SOURCE=sim|paper|runs.csv JOBS=1]"
	@echo "                 - one calibration step of paper 1 (results/<step>/)"
	@echo "make bench [SCENES=lift,metering TIERS=smoke,quick REPEATS=3 BENCH_THREADS=1,2] - wall time, steps/s, memory per tier (results/bench/)"
	@echo "make calibration [FIDELITY=... SOURCE=sim|paper JOBS=...] - the whole chain (results/calibration/)"
	@echo "make adaptive [FIDELITY=quick JOBS=2 BUDGET=8 FACTORS=... REPLICATES=N SEED_OFFSET=k] - surrogate-guided calibration, 1/4 of the runs (results/adaptive/)"
	@echo "make compare-calibrations CHAIN=dir ADAPTIVE=\"dir ...\" [OUT=dir] - the chain and adaptive calibrations side by side"
	@echo "make fill-reuse [FIDELITY=smoke JOBS=2] - fresh fills against fills reused from the box centre (results/fill-reuse/)"
	@echo "make fidelity-cost [SWEEPS=spheres,seeds BASE=quick NO_RUN=1 LEVELS=... COST_ONLY=1] - angle and cost per setting, scaling exponents (results/fidelity-cost/)"
	@echo "make metering-l4|metering-supplementary|metering-speed|metering [FIDELITY=smoke|quick|paper SOURCE=sim|paper]"
	@echo "                 - paper 2's fluted-wheel metering studies (results/metering-<study>/<tier>/)"
	@echo "make status [STUDY=results/pb] - progress and failures of the studies in results/catalogue.sqlite"
	@echo "make study SCENE=drop_pile.py RUNS=runs.json|runs.table STUDY=dir [JOBS= THREADS= RUNNER=local|dask|batch SCHEDULER=tcp://host:8786]"
	@echo "make check-input KIND=params|factors|table|template|observations FILE=... [SCENE=...]"
	@echo "make tier-offsets DIRS=\"results/tier/smoke results/tier/quick\" REF=results/lift-full-cone - each tier against the full cone"
	@echo "make estimators FROM=\"archive/a results/b\" [OUT=dir] - image, surface and angle-ruler readings of the same piles"
	@echo "make archive STUDY=\"results/a results/b\" TO=archive/name - pack studies' finished runs for git (a chain's OUT packs each step)"
	@echo "make restore FROM=archive/name - enter archived runs into the catalogue (where this checkout gives the same key)"
	@echo "make archive-export FROM=archive/name STUDY=dir TO=runs.csv [DESIGN=f.toml] - an archived study as a run table"
	@echo "make bench-runner - local runner scaling: 8 smoke runs with 1 and with 2 jobs (results/bench_runner/)"
	@echo "make profile-checkpoint STATE=.../checkpoint/state-N.bin.gz [NSTEPS=100 BENCH_THREADS=1,2 VERLET=0.5] - steps/s and engine shares of a long run at its checkpoint"

setup:
	@./scripts/setup.sh

setup-test:
	@./scripts/setup.sh test

# Results must not depend on the machine's numeric kernel (issue 27): the whole suite runs under one OpenBLAS
# kernel and the analysis-only tests again under a second, older one, whatever the host sets. On this
# project's machines (AMD EPYC) the two gave different SLSQP paths; a test that differs beyond its tolerance fails.
KERNEL_A := $(shell grep -qw avx2 /proc/cpuinfo 2>/dev/null && echo Haswell || (grep -qw avx /proc/cpuinfo 2>/dev/null && echo Sandybridge || echo Nehalem))
KERNEL_B := Prescott
# one test module per core (pytest-xdist): YADE runs single-threaded in the tests, so 2 cores run 2 modules
TEST_WORKERS ?= $(shell nproc 2>/dev/null || echo 1)
XDIST := -n $(TEST_WORKERS) --dist loadfile
test: setup-test
	OPENBLAS_CORETYPE=$(KERNEL_A) $(PYTEST) -q $(XDIST) --durations=25 tests
	@echo "make test: the analysis-only tests again under a second numeric kernel (OPENBLAS_CORETYPE=$(KERNEL_B))"
	OPENBLAS_CORETYPE=$(KERNEL_B) $(PYTEST) -q $(XDIST) -m "not yade" tests

# do the tests catch a wrong physics? three deliberate faults, each in a scratch copy (scripts/mutation_check.py)
mutation-check: setup
	$(PY) scripts/mutation_check.py

# analysis-only tests (no YADE runs), for quick iteration
test-fast: setup-test
	$(PYTEST) -q $(XDIST) tests -m "not yade"

# the real-YADE tests without the slow ones (marked `slow`, each minutes): the physics checks in a few minutes
test-yade-quick: setup-test
	$(PYTEST) -q $(XDIST) tests -m "yade and not slow"

# the papers' seeds into geometry/; STL=your.stl [N=8 UNITS=mm OUT=dir]: your own seed's clump template
geometry: setup
	$(PY) -m seeddem.geometry.cli build --out $(or $(OUT),geometry) $(if $(STL),--stl $(STL) --n $(or $(N),8) --units $(or $(UNITS),mm))

angle: setup
	@test -n "$(PILE)" || { echo "usage: make angle PILE=path/to/pile.csv [OUT=dir]"; exit 2; }
	$(PY) -m seeddem.angle.measure $(PILE) --out $(or $(OUT),$(dir $(PILE))angle)

FILLS ?= 3
lift: setup
	$(PY) -m seeddem.lift.fills $(if $(CARD),$(if $(filter command line,$(origin FIDELITY)),--fidelity $(FIDELITY)),--fidelity $(FIDELITY)) \
	  --fills $(FILLS) --jobs $(JOBS) $(if $(PARAMS),--params $(PARAMS)) $(if $(CARD),--card $(CARD)) $(if $(OUT),--out $(OUT))

# Paper 1's calibration workflow (seeddem/calibration/). Each step writes results/<step>/ and reads the
# previous step's results/<prev>/step.json; runs already done with the same parameters are reused.
#   SOURCE=sim (default: simulate) | paper (the paper's own table, seconds) | path/to/runs.csv
#   SA_PATH=auto (steepest path from the simulated screening) | paper (Table 4's path)
#   ALLOW_MISSING=1 fits without failed runs; SET="n_seeds=150 ..." adds scene parameters to every run;
#   OUT=dir puts a step (calibration: the whole chain) elsewhere; TIMEOUT=s per run; FACTORS=f.toml the factor
#   file of a SOURCE=runs.csv (default: factors.toml beside the CSV, else the paper's)
SOURCE  ?= sim
SA_PATH ?= auto
CAL_ARGS = --fidelity $(FIDELITY) --source $(SOURCE) --jobs $(JOBS) --path $(SA_PATH) \
	$(if $(ALLOW_MISSING),--allow-missing) $(if $(OUT),--out $(OUT)) $(if $(TIMEOUT),--timeout $(TIMEOUT)) \
	$(if $(FACTORS),--factors $(FACTORS)) $(foreach s,$(SET),--set $(s))
pb steepest bbd optimize validate calibration: setup
	$(PY) -m seeddem.calibration.chain $@ $(CAL_ARGS)

# Adaptive calibration (issue 8, seeddem/calibration/adaptive.py): a Gaussian-process surrogate picks each next run;
# BUDGET = all simulations, validation included (default 8 = 1/4 of paper 1's 34); results/adaptive/
# FACTORS=designs/adaptive_friction.toml (the search box); REPLICATES=N independent calibrations into OUT/rep01..
adaptive: setup
	$(PY) -m seeddem.calibration.adaptive --fidelity $(FIDELITY) --jobs $(JOBS) $(if $(BUDGET),--budget $(BUDGET)) \
	  $(if $(FACTORS),--factors $(FACTORS)) $(if $(REPLICATES),--replicates $(REPLICATES)) $(if $(SEED_OFFSET),--seed-offset $(SEED_OFFSET)) \
	  $(if $(OUT),--out $(OUT)) $(if $(TIMEOUT),--timeout $(TIMEOUT)) $(foreach s,$(SET),--set $(s))

# Paper 1's chain and adaptive calibrations side by side at one tier (issue 8, seeddem/calibration/compare.py):
# simulations, CPU and run wall time summed, answer, validation; OUT/side_by_side.{csv,md,png,json}
compare-calibrations: setup
	@test -n "$(CHAIN)" -a -n "$(ADAPTIVE)" || { echo "usage: make compare-calibrations CHAIN=results/calibration-quick ADAPTIVE=\"results/adaptive-quick ...\" [OUT=dir]"; exit 2; }
	$(PY) -m seeddem.calibration.compare --chain $(CHAIN) --adaptive $(ADAPTIVE) $(if $(OUT),--out $(OUT))

# Fill reuse (issue 8, seeddem/calibration/fill_reuse.py): fresh fills against fills reused from the box centre, 4 points;
# results/fill-reuse/ (FACTORS= the box, default designs/adaptive_friction.toml)
fill-reuse: setup
	$(PY) -m seeddem.calibration.fill_reuse --fidelity $(FIDELITY) --jobs $(JOBS) $(if $(FACTORS),--factors $(FACTORS)) \
	  $(if $(OUT),--out $(OUT)) $(foreach s,$(SET),--set $(s))

# Fidelity against cost and the lift's scaling (issue 8, seeddem/lift/fidelity_cost.py): one setting of the base
# tier varied at a time, 3 fills per level; SWEEPS=spheres,modulus,dt,lift_speed,seeds BASE=quick NO_RUN=1;
# LEVELS=4000,8000 (one sweep's levels) COST_ONLY=1 FILLS_FC=1: the cost's scaling with one fill per level
fidelity-cost: setup
	$(PY) -m seeddem.lift.fidelity_cost --jobs $(JOBS) --base $(or $(BASE),quick) $(if $(SWEEPS),--sweeps $(SWEEPS)) \
	  $(if $(FILLS_FC),--fills $(FILLS_FC)) $(if $(OUT),--out $(OUT)) $(if $(NO_RUN),--no-run) \
	  $(if $(LEVELS),--levels $(LEVELS)) $(if $(COST_ONLY),--cost-only)

# Two `make lift` settings side by side, paired by fill seed (seeddem/lift/compare.py): OUT/comparison.{md,csv,json,png}
lift-compare: setup
	@test -n "$(A)" -a -n "$(B)" || { echo "usage: make lift-compare A=results/lift/one B=results/lift/other [OUT=dir LABELS=a,b]"; exit 2; }
	$(PY) -m seeddem.lift.compare $(A) $(B) $(if $(OUT),--out $(OUT)) $(if $(LABELS),--labels $(LABELS))

# The repose-angle readings side by side on the same piles (seeddem/angle/spread.py): image, surface and the
# emulated digital angle ruler of paper 1's physical test, per tier and pile size; FROM = run, study or archive dirs
estimators: setup
	@test -n "$(FROM)" || { echo "usage: make estimators FROM=\"archive/lift-rolling-quick results/lift\" [OUT=dir]"; exit 2; }
	$(PY) -m seeddem.angle.spread $(FROM) --out $(or $(OUT),results/estimators)

# each tier's angle against the full cone at the same parameters, with its cost (seeddem/lift/tier_offsets.py)
tier-offsets: setup
	@test -n "$(DIRS)" -a -n "$(REF)" || { echo "usage: make tier-offsets DIRS=\"results/tier/smoke results/tier/quick\" REF=results/lift-full-cone [OUT=dir]"; exit 2; }
	$(PY) -m seeddem.lift.tier_offsets $(DIRS) --ref $(REF) $(if $(OUT),--out $(OUT))

lift-trend: setup
	$(PY) -m seeddem.lift.trend --fidelity $(FIDELITY) --fills $(FILLS) --jobs $(JOBS)

# Benchmark (issue 3/8): fresh runs one after the other, medians; results/bench/bench.{json,md}
#   SCENES=lift,metering TIERS=smoke,quick REPEATS=3 BENCH_THREADS=1,2 (the defaults; run it with the machine idle)
# (defaults as variables: a comma inside $(or ...) separates its arguments, so `$(or $(TIERS),smoke,quick)` gave smoke)
SCENES ?= lift,metering
TIERS ?= smoke,quick
REPEATS ?= 3
BENCH_THREADS ?= 1,2
comma := ,
bench: setup
	$(PY) -m seeddem.bench.scenes --scenes $(SCENES) --tiers $(TIERS) --repeats $(REPEATS) --threads $(BENCH_THREADS)

# Paper 2's fluted-wheel metering (issue 5, seeddem/metering/study.py): results/metering-<study>/<tier>/ (make metering:
# results/metering/<tier>/{l4,supplementary,speed}/). SOURCE=paper analyses paper 2's own tables; SET="name=value ..."
# adds scene parameters (SI) to every run; ALLOW_MISSING=1 analyses without failed runs; NO_RUN=1 analyses the runs
# already done without simulating; OUT=dir; TIMEOUT=s per run.
METER_ARGS = --fidelity $(FIDELITY) --source $(SOURCE) --jobs $(JOBS) $(if $(ALLOW_MISSING),--allow-missing) $(if $(NO_RUN),--no-run) \
	$(if $(OUT),--out $(OUT)) $(if $(TIMEOUT),--timeout $(TIMEOUT)) $(foreach s,$(SET),--set $(s))
metering-l4 metering-supplementary metering-speed: setup
	$(PY) -m seeddem.metering.study $(patsubst metering-%,%,$@) $(METER_ARGS)

metering: setup
	$(PY) -m seeddem.metering.study all $(METER_ARGS)

# paper 2's model against each of our departures at its operating point (seeddem/metering/departures.py), and a
# lever scan of one parameter: results/metering-departures/<tier>/, results/metering-lever/<tier>/<param>/
#   make metering-departures [FILLS=3 BASE_FILLS=3] [ONLY=bristles,union_mass]   make metering-lever LEVER=brush_gap=0.002,0.003
metering-departures: setup
	$(PY) -m seeddem.metering.departures --fidelity $(FIDELITY) --jobs $(JOBS) $(if $(filter command line,$(origin FILLS)),--fills $(FILLS)) \
	  $(if $(BASE_FILLS),--base-fills $(BASE_FILLS)) $(if $(ONLY),--only $(ONLY)) $(if $(OUT),--out $(OUT)) $(foreach s,$(SET),--set $(s))

metering-lever: setup
	@test -n "$(LEVER)" || { echo "usage: make metering-lever LEVER=param=v1,v2,... [FILLS=1]"; exit 2; }
	$(PY) -m seeddem.metering.departures --lever $(LEVER) --fidelity $(FIDELITY) --jobs $(JOBS) \
	  $(if $(filter command line,$(origin FILLS)),--fills $(FILLS)) $(if $(OUT),--out $(OUT)) $(foreach s,$(SET),--set $(s))

# the device's STL files (mm) and wheel checks for paper 2's defaults (geometry/device/)
metering-geometry: setup
	$(PY) -m seeddem.geometry.fluted_wheel --out geometry/device


# Sim-to-real gap diagnosis (issue 6, seeddem/gap/): runs shared through results/gap/_runs (run cache).
#   make gap DATA=data.json [MODEL=tied|per_material] [HOLDOUT=lift]  -> results/gap/<name>/report.md
#   make gap DATA=physical [TIER=quick] [OFFLINE=1]   the real case (paper 1 + 2's measurements, 3 splits; OFFLINE: from
#     the cache or a restored archive only, nothing simulated) -> results/gap/physical-<tier>/
#   make gap-synth TRUTH=truth.toml OUT=data.json                      (truth format: docs/guides/gap.md, designs/gap/truth)
#   make gap-validate [TRUTH_DIR=designs/gap/truth]                    -> results/gap-validate/summary.md
#   every gap target: CACHE=dir (the run cache), EFFECTS=a,b (candidate effects; default the whole library),
#   TIER=smoke|quick (the model side's lift: 150 or 1000 seeds; validate: the truth files' tier),
#   PLAN=1 (simulate nothing: the runs the target needs, those the cache holds, the CPU-h of the rest)
#   ARCHIVE=archive/gap-<tier> (pack each run into that archive as it finishes: a session cut mid-study keeps it)
GAP_OPTS = $(if $(CACHE),--cache $(CACHE)) $(if $(TIER),--tier $(TIER)) $(if $(PLAN),--plan) $(if $(ARCHIVE),--archive-to $(ARCHIVE))
GAP_EFFECTS = $(if $(EFFECTS),--effects $(EFFECTS))
gap: setup
	@test -n "$(DATA)" || { echo "usage: make gap DATA=data.json [MODEL=tied|per_material HOLDOUT=lift OUT=dir]"; exit 2; }
	$(PY) -m seeddem.gap.cli --jobs $(JOBS) $(GAP_OPTS) $(if $(filter physical,$(DATA)),real $(if $(OFFLINE),--offline),diagnose $(DATA) $(if $(MODEL),--model $(MODEL)) $(if $(HOLDOUT),--holdout $(HOLDOUT))) $(if $(OUT),--out $(OUT)) $(GAP_EFFECTS)

# the real case's model side (the run cache) and its reports into archive/gap-<tier>/ (make demo quotes
# report/summary.md; make restore FROM=archive/gap-<tier> then make gap DATA=physical TIER=<tier> rebuilds them)
gap-archive: setup
	$(PY) -m seeddem.runs.archive pack $(or $(CACHE),results/gap/_runs) --to archive/gap-$(or $(TIER),smoke)
	$(PY) -c "from seeddem.gap.realcase import archive_report as a; print(a('$(or $(OUT),results/gap/physical-$(or $(TIER),smoke))', 'archive/gap-$(or $(TIER),smoke)/report'))"

gap-synth: setup
	@test -n "$(TRUTH)" -a -n "$(OUT)" || { echo "usage: make gap-synth TRUTH=truth.toml OUT=data.json"; exit 2; }
	$(PY) -m seeddem.gap.cli --jobs $(JOBS) $(GAP_OPTS) synth $(TRUTH) $(OUT)

gap-validate: setup
	$(PY) -m seeddem.gap.cli --jobs $(JOBS) $(GAP_OPTS) validate $(if $(TRUTH_DIR),--truth-dir $(TRUTH_DIR)) $(if $(OUT),--out $(OUT)) $(GAP_EFFECTS)

demo: setup
	$(PY) -m seeddem.demo --out results/demo $(if $(FULL),--full)

clean:
	rm -rf results/demo .pytest_cache

# Run archive (seeddem/runs/archive.py): a long study outlives a session and its machine; its finished runs packed
# into archive/<name>/ (committed) resume it elsewhere: `make restore FROM=archive/<name>`, then the study target.
archive: setup
	@test -n "$(STUDY)" -a -n "$(TO)" || { echo "usage: make archive STUDY=\"results/study ...\" TO=archive/name"; exit 2; }
	$(PY) -m seeddem.runs.archive pack $(STUDY) --to $(TO)

# one archived study's runs as a run table, nothing restored (re-analyse an older code version's runs: make pb SOURCE=...)
archive-export: setup
	@test -n "$(FROM)" -a -n "$(STUDY)" -a -n "$(TO)" || { echo "usage: make archive-export FROM=archive/name STUDY=results/study TO=runs.csv [DESIGN=designs/x.toml]"; exit 2; }
	$(PY) -m seeddem.runs.archive export $(FROM) --study $(STUDY) --to $(TO) $(if $(DESIGN),--design $(DESIGN))

restore: setup
	@test -n "$(FROM)" || { echo "usage: make restore FROM=archive/name"; exit 2; }
	$(PY) -m seeddem.runs.archive restore $(FROM)

# Runs at scale (issue 7): every study target runs through the run catalogue (results/catalogue.sqlite,
# seeddem/runs/catalogue.py); RUNNER=local|dask|batch, SCHEDULER=tcp://host:8786 and THREADS= reach every study
# target through the environment (seeddem/runs/study.py reads them).
status: setup
	@$(PY) -m seeddem.runs.catalogue status $(if $(STUDY),--study $(STUDY)) $(if $(ALL),--all)

study: setup
	@test -n "$(SCENE)" -a -n "$(RUNS)" -a -n "$(STUDY)" || { echo "usage: make study SCENE=drop_pile.py RUNS=runs.json STUDY=results/my_study [JOBS=2]"; exit 2; }
	$(PY) -m seeddem.runs.study $(SCENE) $(RUNS) --study $(STUDY) $(if $(filter-out 1,$(JOBS)),--jobs $(JOBS)) \
	  $(if $(THREADS),--threads $(THREADS)) $(if $(TIMEOUT),--timeout $(TIMEOUT)) $(if $(RUNNER),--runner $(RUNNER)) \
	  $(if $(SCHEDULER),--scheduler $(SCHEDULER))

check-input: setup
	@test -n "$(KIND)" -a -n "$(FILE)" || { echo "usage: make check-input KIND=params|factors|table|template|observations FILE=path [SCENE=name]"; exit 2; }
	@$(PY) -m seeddem.runs.validation $(KIND) $(FILE) $(if $(SCENE),--scene $(SCENE))

# steps/s and engine shares of a saved scene (a long run's checkpoint) at 1 and 2 threads, without the hours before it
profile-checkpoint: setup
	@test -n "$(STATE)" || { echo "usage: make profile-checkpoint STATE=results/.../checkpoint/state-000002.bin.gz [NSTEPS=100 BENCH_THREADS=1,2]"; exit 2; }
	@for j in $(subst $(comma), ,$(BENCH_THREADS)); do echo "threads $$j:"; STATE=$(abspath $(STATE)) NSTEPS=$(or $(NSTEPS),100) $(if $(VERLET),VERLET=$(VERLET)) \
	  $${SEEDDEM_YADE:-yade} -j$$j -n -x yade_scripts/profile_checkpoint.py 2>&1 | grep PROFILE; done

bench-runner: setup
	$(PY) -m seeddem.bench.runner --runs $(or $(RUNS),8) --jobs $(or $(filter-out 1,$(JOBS)),2)
