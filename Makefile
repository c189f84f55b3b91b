# flexlink_control: the two commands of the README, and a few more.
#   make demo   set up .venv and run the paper's regulation scenario on the embedded simulator
#   make test   set up .venv, lint (ruff) and run the whole test suite
#   make test-fast   lint and the tests without ROS processes or long runs (minutes)
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo
SCENARIO ?= regulation

.PHONY: venv demo test test-fast lint bench figures clean

$(STAMP): requirements.txt requirements-dev.txt constraints.txt setup.py
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt -c constraints.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/python scripts/demo.py --scenario $(SCENARIO) --out $(OUT)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q test

test-fast: lint
	$(BIN)/python -m pytest -q -m "not ros and not slow" test

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

figures: $(STAMP)
	$(BIN)/python scripts/demo.py --scenario regulation --out docs/figures/regulation
	$(BIN)/python scripts/demo.py --scenario tracking --out docs/figures/tracking
	rm -rf docs/figures/*/bag docs/figures/*/*.log docs/figures/*/report.html

clean:
	rm -rf build install log out .pytest_cache
