# exo: `make demo` and `make test` set everything up on first use (Python 3.12 venv in .venv,
# pinned dependencies, exo_msgs built with rosidl). See scripts/bootstrap.sh.
SHELL := /bin/bash
VENV  ?= .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.exo-stamp
MSGS  := $(wildcard exo_msgs_py/msg/*.msg) $(wildcard exo_msgs_py/tf2_msgs/msg/*.msg)
SETUP_INPUTS := pyproject.toml scripts/bootstrap.sh scripts/common.sh scripts/build_msgs.sh scripts/constraints.txt \
                exo_msgs_py/CMakeLists.txt exo_msgs_py/msg_package.cmake exo_msgs_py/package.xml $(MSGS) \
                exo_msgs_py/tf2_msgs/CMakeLists.txt exo_msgs_py/tf2_msgs/package.xml

.PHONY: demo test test-fast venv msgs clean lint install wheel-check

demo: $(STAMP)
	$(VENV)/bin/exo demo

test: $(STAMP)
	$(PY) -m pytest -q --durations=15
	$(MAKE) --no-print-directory lint

# Everyday tier (about a minute): the numerical core, bag I/O, config and the offline pipeline,
# without the tests marked slow (each over a second or so), the live node suite, the
# real-data validation, the fuzz runs and the Dask cluster tests. `make test` runs them all.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow" --ignore=tests/validation --ignore=tests/exo_ros \
		--ignore=tests/fuzz
	$(VENV)/bin/ruff check .

# Put `exo` on PATH: a link to $(VENV)/bin/exo in $(PREFIX)/bin (or `source .venv/bin/activate`).
PREFIX ?= $(HOME)/.local
install: $(STAMP)
	mkdir -p $(PREFIX)/bin
	ln -sf $(abspath $(VENV))/bin/exo $(PREFIX)/bin/exo
	@case ":$$PATH:" in *":$(PREFIX)/bin:"*) ;; *) echo "add $(PREFIX)/bin to PATH";; esac

# The wheel with its package data, installed in a clean venv, runs `exo demo`.
wheel-check: $(STAMP)
	VENV=$(VENV) scripts/wheel_check.sh

# Style (ruff, with rclpy banned outside exo_ros), the import contracts (import-linter) and
# the types (mypy) of the packages.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

# Rebuilt when missing or older than any set-up input.
$(STAMP): $(SETUP_INPUTS)
	VENV=$(VENV) scripts/bootstrap.sh

venv: $(STAMP)

# Rebuild only the messages (after editing exo_msgs_py/msg/*.msg) into the existing venv.
msgs:
	@test -x $(PY) || { echo "no $(VENV): run 'make venv' first" >&2; exit 1; }
	scripts/build_msgs.sh $(VENV)

clean:
	rm -rf $(VENV) build out .pytest_cache .ruff_cache .mypy_cache .import_linter_cache *.egg-info
	find . -path ./.git -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
