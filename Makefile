# The two commands a new user needs: `make demo` and `make test`. Both build .venv from the lock
# file (exact versions with hashes) when it is missing or older than the lock or pyproject.toml;
# nothing else has to be installed by hand. `. .venv/bin/activate` then puts `atcrf` on PATH.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.txt
LATEST := .venv-latest
DEMO_DIR ?= demo-workspace

.PHONY: demo test test-all test-latest lint lock bench venv clean

venv: $(STAMP)

$(STAMP): $(LOCK) pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
		|| { echo "atcrf needs Python 3.11 or newer: $(PYTHON) is $$($(PYTHON) --version 2>&1); try make PYTHON=python3.11" >&2; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m pipeline.demo $(DEMO_DIR)
	@echo "atcrf is $(BIN)/atcrf; . $(BIN)/activate puts it on PATH"

# pytest-timeout, the markers and the default `-m 'not slow'` are set in pyproject.toml
test: lint
	$(BIN)/python -m pytest -q

test-all: lint
	$(BIN)/python -m pytest -q -m ''

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# Re-resolve the lock to the newest releases that pyproject.toml's ranges allow (needs the index).
lock: $(STAMP)
	$(BIN)/pip-compile --quiet --upgrade --generate-hashes --allow-unsafe --all-build-deps --strip-extras \
		--no-emit-index-url --no-emit-find-links --extra test --extra dask --extra dev \
		--output-file $(LOCK) pyproject.toml

# The suite (not lint) in a fresh venv with the newest releases pyproject.toml allows, not the lock:
# a breaking release shows here before a user meets it. The versions tried land in $(LATEST)/freeze.txt.
test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install --quiet --upgrade pip
	$(LATEST)/bin/python -m pip install --quiet --upgrade -e '.[test,dask,dev]'
	$(LATEST)/bin/python -m pip freeze --exclude-editable > $(LATEST)/freeze.txt
	$(LATEST)/bin/python -m pytest -q

bench: $(STAMP)
	for b in bench/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) $(LATEST) $(DEMO_DIR) .pytest_cache
