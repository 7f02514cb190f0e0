# Every target creates the virtual environment on first use (.venv, stamp file .venv/.installed).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: dataset test test-all validate train bench mutation clean-data

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,torch]'
	touch $(STAMP)

## main job: a small drive-by dataset in data/datasets/small/
dataset: $(STAMP)
	$(PY) -m pipeline.generate $(ARGS)

## fast test suite (slow cases deselected)
test: $(STAMP)
	$(PY) -m pytest -q -m "not slow" $(ARGS)

## every test, slow integration cases included
test-all: $(STAMP)
	$(PY) -m pytest -q $(ARGS)

## the paper's sensitivity analysis -> data/validation/
validate: $(STAMP)
	$(PY) -m pipeline.validate $(ARGS)

## baseline regressor -> data/models/<name>/
train: $(STAMP)
	$(PY) -m pipeline.train $(ARGS)

## throughput benchmark -> data/bench/bench.json
bench: $(STAMP)
	$(PY) -m pipeline.bench $(ARGS)

## mutation testing of physics, simulation and storage (mutmut; MUTATION_BUDGET_S caps the run)
MUTATION_BUDGET_S ?= 3600
mutation: $(STAMP)
	rm -rf mutants
	-timeout $(MUTATION_BUDGET_S) $(VENV)/bin/mutmut run --max-children 2
	$(PY) tests/mutation_score.py

clean-data:
	rm -rf data/validation data/datasets data/models data/bench outputs multirun logs mutants
