# `make run` and `make test` each create (or refresh, when pyproject.toml changes) the
# virtualenv .venv in the repo. torch==2.13.0 is installed first: it is the CPU wheel on
# our machines; a plain `torch` requirement would pull a CUDA build of several GB.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
PIP    := $(PY) -m pip --disable-pip-version-check --quiet

.PHONY: run test test-fast lint format bench venv clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install torch==2.13.0
	$(PIP) install -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# A second `make run` keeps the previous run as results/quickstart.previous (one generation back).
run: venv
	@if [ -d results/quickstart ]; then rm -rf results/quickstart.previous && mv results/quickstart results/quickstart.previous && \
		echo "make run: the previous run is now results/quickstart.previous"; fi
	$(PY) -m rllib_moeguide.tune --config tune_configs/quickstart.yaml --output results

test: venv
	bash ci/pytest.sh $(PY)

# The edit loop's tier: the unit tests (no Ray, no subprocess sweeps), in under a minute.
test-fast: venv
	bash ci/pytest.sh $(PY) tests/unit

# ruff (settings in pyproject.toml): what CI checks before the tests; `make format` rewrites the files.
lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: venv
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: venv
	$(PY) bench/similarity.py
	$(PY) bench/overhead.py

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
