# Two entry points (README quick start): `make demo` and `make test`. Both create .venv first.
# MAVProxy (a peer of the SITL tests) is installed with --no-deps: its GUI dependencies are not
# needed headless.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint bench clean

$(BIN)/.installed: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	$(BIN)/pip install -q --no-deps mavproxy  # a peer of the SITL tests, without its GUI deps
	touch $@

demo: $(BIN)/.installed
	$(BIN)/gcs-hybrid sitl

# The suite starts some 80 Python processes (the SITL vehicle, the CLI): bytecode cached as
# Python does by default, even where the environment turns that off (PYTHONDONTWRITEBYTECODE).
test: $(BIN)/.installed
	$(BIN)/ruff check .
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest

bench: $(BIN)/.installed
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
