# The project's two commands: `make demo` and `make test`. Both create the virtual environment
# (.venv, from PyPI) on first use, so a fresh machine needs nothing but Python 3.10+ and make.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT ?= demo-output

.PHONY: env test test-fast lint lint-imports typecheck pytest pytest-fast demo clean

$(STAMP): pyproject.toml setup.py setup.cfg
	$(PYTHON) -m venv $(VENV)
	@echo "installing the package and its dependencies into $(VENV) (log: $(VENV)/install.log)"
	$(BIN)/python -m pip install --disable-pip-version-check -e '.[dev,ros]' > $(VENV)/install.log 2>&1 \
		|| { tail -n 50 $(VENV)/install.log; exit 1; }
	touch $(STAMP)

env: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .

typecheck: $(STAMP)
	$(BIN)/mypy

# The import-linter contracts of pyproject.toml: the package's layers, no cycles across them.
lint-imports: $(STAMP)
	$(BIN)/lint-imports --no-cache

# pytest's exit status 5 (no tests collected) is non-zero, so it fails the target too.
pytest: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

test: lint lint-imports typecheck pytest

# The edit loop: the same gates on the unit tests only (no DDS, no colcon, no slow closed loops).
pytest-fast: $(STAMP)
	$(BIN)/python -m pytest tests/unit -m "not slow" $(PYTEST_ARGS)

test-fast: lint lint-imports typecheck pytest-fast

demo: $(STAMP)
	$(BIN)/kachaka-lidar demo --out $(OUT) $(DEMO_ARGS)

clean:
	rm -rf build install log .mypy_cache .pytest_cache .ruff_cache
