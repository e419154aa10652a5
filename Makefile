# sstt_mj: two commands on a fresh clone.
#   make demo   create .venv if missing, install, run the paper case on the embedded motion
#   make test   create .venv if missing, install, run the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: demo test test-all bench readme-numbers clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/sstt run --out runs/demo --overwrite
	@echo "sstt is in $(BIN): run $(BIN)/sstt or \`source $(BIN)/activate\`"

# the tests also use OpenSeesPy (the opensees extra); where it cannot be installed its
# tests skip, saying why
OPENSEES_STAMP = $(VENV)/.opensees

$(OPENSEES_STAMP): pyproject.toml | $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[test,opensees]" || \
		echo "make: the opensees extra did not install; tests/test_opensees.py will skip"
	touch $(OPENSEES_STAMP)

# the tests spread over every core (pytest-xdist, in the test extra), one worker more than
# cores: many tests wait on subprocesses, sockets and real-time loops (on 2 cores: 181 s
# with 3 workers against 227 s with 2, measured side by side)
WORKERS = $(shell $(BIN)/python -c 'import os; print((os.cpu_count() or 1) + 1)' 2>/dev/null || echo 2)
# bytecode caches are written for the tests even where PYTHONDONTWRITEBYTECODE is set: about
# a hundred Python processes start during them, and without the caches each one compiles
# sstt_mj's sources again and each worker rewrites every test module's asserts again
# (they go to __pycache__, which git ignores). tests/conftest.py fills numba's cache once
# (python -m sstt_mj.coupling.precompile) while the workers collect the tests.
TEST_ENV = PYTHONDONTWRITEBYTECODE=

test: $(STAMP) $(OPENSEES_STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q -m "not slow" -n $(WORKERS) --dist worksteal

test-all: $(STAMP) $(OPENSEES_STAMP)
	$(TEST_ENV) $(BIN)/python -m pytest -q -n $(WORKERS) --dist worksteal

bench: $(STAMP)
	$(BIN)/python bench/bench_backbone.py

readme-numbers: $(STAMP)
	$(BIN)/python bench/readme_numbers.py --write README.md

clean:
	rm -rf runs dist build
