# Every target creates the virtual environment on first use (.venv, stamp file .venv/.installed).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: dataset test test-all validate train train-mix evaluate detect bench mutation clean-data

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

## baseline regressor -> data/models/<name>/, scored on held-out runs and on test_small
## (train_small and test_small are generated first when data/datasets/ lacks them)
train: $(STAMP) data/datasets/train_small/runs.parquet data/datasets/test_small/runs.parquet
	$(PY) -m pipeline.train $(ARGS)

## a dataset preset that make train needs: runs.parquet is written when the dataset is complete
data/datasets/%/runs.parquet: | $(STAMP)
	$(PY) -m pipeline.generate dataset=$*

## the vehicle-mix model -> data/models/$(MIX)/, then scored on test_shift (another vehicle and irregularity
## class) -> data/evaluations/$(MIX)-test_shift/; e.g. make train-mix MIX=mix-fsim ARGS="label=fsim_hz"
MIX ?= mix
train-mix: $(STAMP) data/datasets/train_mix/runs.parquet data/datasets/test_mix/runs.parquet data/datasets/test_shift/runs.parquet
	$(PY) -m pipeline.train --config-name train_mix name=$(MIX) $(ARGS)
	$(PY) -m pipeline.evaluate model_path=data/models/$(MIX) dataset_dir=data/datasets/test_shift allow_config_differences=true

## score a saved model on a dataset -> data/evaluations/<model>-<dataset>/
evaluate: $(STAMP)
	$(PY) -m pipeline.evaluate $(ARGS)

## change detection on repeated passages -> data/detection/<name>/ (docs/fleet.md: the datasets it reads)
detect: $(STAMP)
	$(PY) -m pipeline.detect $(ARGS)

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
	rm -rf data/validation data/datasets data/models data/evaluations data/detection data/bench outputs multirun logs mutants
