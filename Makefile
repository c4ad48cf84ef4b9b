# The two commands a fresh machine needs are `make demo` and `make test`;
# both create .venv and install teleassist into it first.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint stress bench install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade "pip>=23.1" "setuptools>=68"
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/teleassist demo

test: $(STAMP)
	$(BIN)/pytest

# The whole suite RUNS times in a row with every core kept busy: a flaky test is a bug to find.
RUNS ?= 20
stress: $(STAMP)
	$(BIN)/python tests/stress.py --runs $(RUNS)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info
