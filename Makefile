# exo: `make demo` and `make test` set everything up on first use (Python 3.12 venv in .venv,
# pinned dependencies, exo_msgs built with rosidl). See scripts/bootstrap.sh.
SHELL := /bin/bash
VENV  ?= .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.exo-stamp
MSGS  := $(wildcard exo_msgs_py/msg/*.msg) $(wildcard exo_msgs_py/tf2_msgs/msg/*.msg)
SETUP_INPUTS := pyproject.toml scripts/bootstrap.sh scripts/build_msgs.sh scripts/constraints.txt \
                exo_msgs_py/CMakeLists.txt exo_msgs_py/package.xml $(MSGS) \
                exo_msgs_py/tf2_msgs/CMakeLists.txt exo_msgs_py/tf2_msgs/package.xml

.PHONY: demo test test-fast venv msgs clean lint

demo: $(STAMP)
	$(VENV)/bin/exo demo

test: $(STAMP)
	$(PY) -m pytest -q
	$(MAKE) --no-print-directory lint

# Everyday tier: the numerical core, bag I/O, config and the offline pipeline; not the live
# node suite, the real-data validation, the fuzz runs or the Dask cluster tests.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow" --ignore=tests/validation --ignore=tests/exo_ros \
		--ignore=tests/fuzz
	$(VENV)/bin/ruff check .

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
