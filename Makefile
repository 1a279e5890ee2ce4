# One command to set up and run, one to set up and test. Everything lands in .venv.
VENV ?= .venv
PY := $(VENV)/bin/python
# The CPU build of torch 2.13.0 lies on this machine's disk; elsewhere pip takes it from PyPI.
FIND_LINKS := $(if $(wildcard /opt/wheels),--find-links /opt/wheels,)
PIP_INSTALL := $(PY) -m pip install --quiet $(FIND_LINKS) -c constraints.txt

.PHONY: setup run up test lint bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PIP_INSTALL) -e '.[dev]'
	touch $@

run: setup
	$(VENV)/bin/interpret demo

up: setup
	$(VENV)/bin/interpret up

test: setup
	$(VENV)/bin/pytest -q

lint: setup
	$(VENV)/bin/ruff check .

bench: setup
	$(VENV)/bin/interpret bench sim
	$(VENV)/bin/interpret bench train

clean:
	rm -rf $(VENV) .pytest_cache
