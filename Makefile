# flexlink_control: the two commands of the README, and a few more.
#   make demo   set up .venv and run the paper's regulation scenario on the embedded simulator
#   make test   set up .venv and run the test suite
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/demo
SCENARIO ?= regulation

.PHONY: venv demo test bench figures clean

$(STAMP): requirements.txt requirements-dev.txt constraints.txt setup.py
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt -c constraints.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/python scripts/demo.py --scenario $(SCENARIO) --out $(OUT)

test: $(STAMP)
	$(BIN)/python -m pytest -q test

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

figures: $(STAMP)
	$(BIN)/python scripts/demo.py --scenario regulation --out docs/figures/regulation
	$(BIN)/python scripts/demo.py --scenario tracking --out docs/figures/tracking
	rm -rf docs/figures/*/bag docs/figures/*/*.log

clean:
	rm -rf build install log out .pytest_cache
