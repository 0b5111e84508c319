# smcsq: every target sets up its own virtual environment (.venv) first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
SMCSQ  := $(BIN)/smcsq
# The main job: the project card's example (thesis section 4.2.3.3).
SCENARIO ?= configs/aircraft_throttle_only.yaml
# Canonical scenarios whose metrics are committed under results/ (golden files).
GOLDEN_CONFIGS := $(sort $(wildcard configs/*.yaml)) $(sort $(wildcard configs/realistic/*.yaml))
SWEEPS := $(sort $(wildcard configs/sweeps/*.yaml))
# Issue 27: amplitude x Q weight maps of the realistic scenarios (minutes each, so not in
# the golden test; their tables are committed under results/sweeps/ and docs/realistic.md
# reads them).
REALISTIC_SWEEPS := $(sort $(wildcard configs/sweeps/realistic/*.yaml))
TUNES := $(sort $(wildcard configs/tune/*.yaml))

MUTATION_STAMP := $(VENV)/.mutation-installed

.PHONY: help install run test test-slow test-cluster test-all lint docs golden reproduce sweep tune bench mutation report clean

help:
	@echo "make run        set up and run $(SCENARIO) into results/"
	@echo "make test       set up and run the default test suite (what CI runs)"
	@echo "make test-slow  the slow numerical checks (marker 'slow')"
	@echo "make test-cluster  tests with real servers: PostgreSQL, Dask (marker 'cluster')"
	@echo "make lint       ruff, and the import layers (import-linter)"
	@echo "make docs       the documentation site into site/ (mkdocs build --strict)"
	@echo "make reproduce  every thesis scenario and sweep into results/"
	@echo "make sweep      every sweep under configs/sweeps/ into results/sweeps/"
	@echo "make tune       every study under configs/tune/ into results/tune/ (resumes)"
	@echo "make golden     regenerate the committed golden metrics under results/"
	@echo "make bench      benchmarks (figures printed; nothing asserted)"
	@echo "make report     results/index.html: every run, sweep and study under results/"
	@echo "make mutation   mutation testing (slow, not in CI); writes mutation/summary.md"
	@echo "make clean      remove the virtual environment and caches"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,dask,docs,postgres]'
	@# Bytecode now: with PYTHONDONTWRITEBYTECODE set (as in some sandboxes and CI images)
	@# every run would otherwise compile smcsq's modules again (0.1-0.3 s of its start).
	$(BIN)/python -m compileall -q src
	@touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(SMCSQ) run $(SCENARIO)

# One pytest worker per core (pytest-xdist), a test file's tests on one worker (their
# module fixtures are built once): the suite's ~6 CPU minutes in about half on two cores.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# A throwaway PostgreSQL server (Debian's postgresql binaries; the tests are skipped with
# a message without them), a Dask scheduler and workers, each its own process.
test-cluster: $(STAMP)
	$(BIN)/python -m pytest -q -m cluster

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "slow or not slow"

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks mutation tools
	$(BIN)/lint-imports --no-cache

# The site (mkdocs.yml, pages under docs/), offline; --strict turns every warning into
# an error. The suite builds it too (tests/test_docs.py).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

reproduce: $(STAMP)
	$(SMCSQ) run $(GOLDEN_CONFIGS) --out results
	@for s in $(SWEEPS) $(REALISTIC_SWEEPS); do $(SMCSQ) sweep $$s --out results/sweeps || exit $$?; done
	$(BIN)/python -m tools.realistic_map $(foreach s,$(filter %_amplitude.yaml,$(REALISTIC_SWEEPS)),results/sweeps/$(basename $(notdir $(s))))

sweep: $(STAMP)
	@for s in $(SWEEPS) $(REALISTIC_SWEEPS); do $(SMCSQ) sweep $$s --out results/sweeps || exit $$?; done
	$(BIN)/python -m tools.realistic_map $(foreach s,$(filter %_amplitude.yaml,$(REALISTIC_SWEEPS)),results/sweeps/$(basename $(notdir $(s))))

# Studies resume: an interrupted `make tune` continues where it stopped.
tune: $(STAMP)
	@for t in $(TUNES); do $(SMCSQ) tune $$t --out results/tune --resume || exit $$?; done

golden: $(STAMP)
	$(BIN)/python -m tools.golden --write

# The mutated modules are the one line `only_mutate` under [tool.mutmut] in pyproject.toml.
$(MUTATION_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,dask,docs,postgres,mutation]'
	@touch $(MUTATION_STAMP)

mutation: $(MUTATION_STAMP)
	$(BIN)/python mutation/run.py

# One table of every figure (date, load, a verdict per target), also written to
# docs/performance_table.md, which the docs' performance page includes.
bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py $(if $(BENCH_FULL),--full,)

report: $(STAMP)
	$(SMCSQ) report results

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .import_linter_cache src/*.egg-info mutants mutants.log site
