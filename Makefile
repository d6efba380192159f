# Set-up happens on first use: `make compare` or `make test` on a fresh checkout creates .venv
# with the Python that .python-version names (pyenv resolves it) and installs the project.
PYTHON ?= python
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The main job needs only the runtime dependencies: `make compare` installs those alone, so a first
# run does not wait for the test, docs and cluster tools; `make test` adds the dev extra.
RUNTIME := $(VENV)/.runtime
# The warning filters are pyproject.toml's (deprecations attributed to this project's modules are
# errors, upstream ones are shown): a -W here would override them, and pytest's -W matches a module
# name exactly, not a package and its submodules.
# Two workers (the 2-core machine the suite is timed on); --dist loadfile keeps each file's tests
# in one worker, in order, so tests of a file that share a folder or a module-level state never
# run at once. `make test PYTEST_FLAGS=` runs serially.
PYTEST_FLAGS := -n 2 --dist loadfile

.PHONY: compare test lint format benchmark reproduction docs notebooks

$(RUNTIME): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else "mesa-rtd needs Python >= 3.12 (found " + sys.version.split()[0] + "); install it with pyenv, which reads .python-version")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	@touch $(RUNTIME)

$(STAMP): $(RUNTIME)
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

compare: $(RUNTIME)
	$(BIN)/mesa-rtd compare

# The README's test command, and CI's (.ci/run): the lint first, then the suite.
test: $(STAMP) lint
	$(BIN)/python -m pytest $(PYTEST_FLAGS)

# The documentation site, into docs/_build/html (open docs/_build/html/index.html). Warnings are
# errors (-W), every cross-reference must resolve (-n); the notebooks are shown as stored, not run.
docs: $(STAMP)
	$(BIN)/sphinx-build -j auto -n -W --keep-going -b html docs docs/_build/html

# The notebooks run top to bottom as shipped and stored with their outputs, which the docs show
# (the suite checks that what is stored is what they show).
notebooks: $(STAMP)
	cd notebooks && ../$(BIN)/jupyter execute --inplace *.ipynb

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

benchmark: $(STAMP)
	$(BIN)/python benchmarks/segment_steps.py

# Every generated study, from scratch, into REPRODUCTION.md: the paper's sweep (the file), then
# the task variants, any-target learning, long arms and the torque-budget control (a section each,
# batch/sections.py), then the verdicts on top (batch/summary.py).
reproduction: $(STAMP)
	$(BIN)/mesa-rtd sweep --config batch/paper.toml --engine compiled --processes 2 --overwrite --out out/reproduction
	$(BIN)/mesa-rtd report out/reproduction --out batch/reproduction --reproduction REPRODUCTION.md
	$(BIN)/mesa-rtd sweep --config batch/variants.toml --engine compiled --processes 2 --overwrite --no-csv --out out/variants
	$(BIN)/mesa-rtd report out/variants --out batch/variants_study --reproduction REPRODUCTION.md --section "Task variants"
	$(BIN)/python -m mesa_rtd_batch.any_target --out batch/any_target_study --markdown REPRODUCTION.md --section "Any-target learning"
	$(BIN)/mesa-rtd sweep --config batch/long_arms.toml --engine compiled --processes 2 --overwrite --no-csv --out out/long_arms
	$(BIN)/mesa-rtd report out/long_arms --out batch/long_arms_study --reproduction REPRODUCTION.md --section "Beyond the paper"
	$(BIN)/python -m mesa_rtd_batch.positive_controls --out out/positive_controls --study batch/positive_controls_study --markdown REPRODUCTION.md
	$(BIN)/mesa-rtd sweep --config batch/torque.toml --engine compiled --processes 2 --overwrite --no-csv --out out/torque
	$(BIN)/mesa-rtd report out/torque --out batch/torque_study --reproduction REPRODUCTION.md --section "Torque budget"
	$(BIN)/python -m mesa_rtd_batch.summary REPRODUCTION.md
