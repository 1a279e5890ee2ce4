# One command to set up and run, one to set up and test. Everything lands in .venv.
VENV ?= .venv
PY := $(VENV)/bin/python
# The CPU build of torch 2.13.0 lies on this machine's disk; elsewhere pip takes it from PyPI.
FIND_LINKS := $(if $(wildcard /opt/wheels),--find-links /opt/wheels,)
PIP_INSTALL := $(PY) -m pip install --quiet $(FIND_LINKS) -c constraints.txt

.PHONY: setup run up test test-fast browser deploy-tools lint typecheck bench clean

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

# The whole suite: pytest, then the compose stack built, started and tested (tests/run.sh builds
# its images while pytest runs).
test: setup browser deploy-tools
	tests/run.sh

# The inner loop: everything not marked slow (no browser, no long training or recovery runs),
# on two pytest-xdist workers; a file's tests stay on one worker (--dist loadfile).
test-fast: setup
	$(VENV)/bin/pytest -q -m "not slow" -n 2

# The browser tests drive Debian's chromium. When it is missing, root installs it with apt (as
# .ci/run does); anyone else is told how, and the run stops instead of skipping those tests.
# INTERPRET_TEST_SKIP_BROWSER=1 skips them knowingly.
browser:
	@command -v chromium >/dev/null 2>&1 || [ -n "$$INTERPRET_TEST_SKIP_BROWSER" ] || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    echo "installing Debian's chromium for the browser tests" && apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  { echo "make test: the browser tests need Debian's chromium: run 'sudo apt-get install" \
	         "chromium', or set INTERPRET_TEST_SKIP_BROWSER=1 to skip them knowingly" >&2; \
	    exit 1; }

# The compose tests need Docker's engine and docker-compose, and debootstrap for the base image
# (no registry is reachable here): root installs Debian's with apt when one is missing; anyone
# else is told how. INTERPRET_TEST_SKIP_DEPLOY=1 leaves the compose tests out knowingly.
DEPLOY_TOOLS := dockerd:docker.io docker-compose:docker-compose debootstrap:debootstrap
deploy-tools:
	@[ -n "$$INTERPRET_TEST_SKIP_DEPLOY" ] && exit 0; missing=""; PATH="$$PATH:/usr/sbin:/sbin"; \
	for pair in $(DEPLOY_TOOLS); do \
	  command -v $${pair%%:*} >/dev/null 2>&1 || missing="$$missing $${pair#*:}"; \
	done; [ -z "$$missing" ] && exit 0; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing Debian's$$missing for the compose tests" && apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	else \
	  echo "make test: the compose tests need$$missing: run 'sudo apt-get install$$missing'" \
	       "(and run make test as root: it starts a Docker engine of its own), or set" \
	       "INTERPRET_TEST_SKIP_DEPLOY=1 to leave them out knowingly" >&2; exit 1; \
	fi

lint: setup typecheck
	$(VENV)/bin/ruff check .

# mypy over the files pyproject.toml's [tool.mypy] names (strict on shared/); 0 errors expected.
typecheck: setup
	$(VENV)/bin/mypy

bench: setup
	$(VENV)/bin/interpret bench sim
	$(VENV)/bin/interpret bench train

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache

# The compose stack built, started and tested on this machine, with an engine of its own when
# none answers (deploy/compose-test.sh: images, volumes and the engine's state stay in var/).
.PHONY: test-deploy
test-deploy: setup
	deploy/compose-test.sh
