# Every target creates the virtual environment on first use (.venv). Two install stamps:
# .venv/.installed-base (pip install -e .: what generation, training and the analyses need),
# .venv/.installed-torch (adds the [torch] extra, the CPU build: make train-cnn) and
# .venv/.installed-dev (adds the extras the tests need: [dev] on top of torch).
# make dataset installs the base only; make test adds the rest on top.
# Variables (the only ones accepted on the command line; any other is refused, see below):
#   ARGS               overrides passed to the app, e.g. make dataset ARGS="dataset=tiny"
#   MIX                model name of make train-mix
#   MUTATION_BUDGET_S  time cap of make mutation [s]
#   PYTHON             the interpreter that creates .venv (3.11 to 3.13)
#   TORCH_INDEX        the package index of the CPU build of torch (make test)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-base
TORCH_STAMP := $(VENV)/.installed-torch
DEV_STAMP := $(VENV)/.installed-dev
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu

# make dataset dataset=tiny would set a make variable nobody reads and build small: refused
KNOWN_VARIABLES := ARGS MIX MUTATION_BUDGET_S PYTHON TORCH_INDEX
UNKNOWN_VARIABLES := $(filter-out $(KNOWN_VARIABLES),$(foreach v,$(.VARIABLES),$(if $(filter command line,$(origin $(v))),$(v))))
ifneq ($(UNKNOWN_VARIABLES),)
$(error unknown variable '$(firstword $(UNKNOWN_VARIABLES))=$(value $(firstword $(UNKNOWN_VARIABLES)))'; pass overrides as make $(or $(firstword $(MAKECMDGOALS)),dataset) ARGS="$(strip $(foreach v,$(UNKNOWN_VARIABLES),$(v)=$(value $(v))))" (known variables: $(KNOWN_VARIABLES)))
endif

.PHONY: dataset test test-all validate train train-cnn learning-curve train-mix evaluate detect show bench band-accuracy mutation clean-data

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(STAMP)

# torch in a step of its own: only its packages are looked up on TORCH_INDEX as well
$(TORCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet --extra-index-url $(TORCH_INDEX) -e '.[torch]'
	touch $(TORCH_STAMP)

$(DEV_STAMP): $(TORCH_STAMP)
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(DEV_STAMP)

## main job: a small drive-by dataset in data/datasets/small/
dataset: $(STAMP)
	$(PY) -m pipeline.generate $(ARGS)

## fast test suite (slow cases deselected), on every core: pytest-xdist, the tests of a file on one worker
test: $(DEV_STAMP)
	$(PY) -m pytest -q -m "not slow" -n auto --dist loadfile $(ARGS)

## every test, slow integration cases included
test-all: $(DEV_STAMP)
	$(PY) -m pytest -q $(ARGS)

## the paper's sensitivity analysis -> data/validation/
validate: $(STAMP)
	$(PY) -m pipeline.validate $(ARGS)

## baseline regressor -> data/models/<name>/, scored on held-out runs and on test_small (features on every core)
## (train_small and test_small are generated first when data/datasets/ lacks them)
train: $(STAMP) data/datasets/train_small/runs.parquet data/datasets/test_small/runs.parquet
	$(PY) -m pipeline.train n_jobs=-1 $(ARGS)

## the 1-D CNN on raw windows (model=cnn; torch, CPU build), the ensemble and their mean (model=blend)
## -> data/models/cnn/, scored on held-out runs and on test_small like make train's models; under 10 min
train-cnn: $(TORCH_STAMP) data/datasets/train_small/runs.parquet data/datasets/test_small/runs.parquet
	$(PY) -m pipeline.train model=blend name=cnn n_jobs=-1 $(ARGS)

## the learning curve of make train's models (8 ... 512 training runs, 2 draws each) -> data/models/learning_curve/
## learning_curve.png and metrics.json; about 6 minutes on top of a make train
learning-curve: $(STAMP) data/datasets/train_small/runs.parquet data/datasets/test_small/runs.parquet
	$(PY) -m pipeline.train name=learning_curve 'learning_curve.n_runs=[8,16,32,64,128,256,512]' n_jobs=-1 $(ARGS)

## a dataset preset that make train needs: runs.parquet is written when the dataset is complete
data/datasets/%/runs.parquet: | $(STAMP)
	$(PY) -m pipeline.generate dataset=$*

## the vehicle-mix model -> data/models/$(MIX)/, then scored on test_shift (another vehicle and irregularity
## class) -> data/evaluations/$(MIX)-test_shift/; e.g. make train-mix MIX=mix-fsim ARGS="label=fsim_hz"
MIX ?= mix
train-mix: $(STAMP) data/datasets/train_mix/runs.parquet data/datasets/test_mix/runs.parquet data/datasets/test_shift/runs.parquet
	$(PY) -m pipeline.train --config-name train_mix name=$(MIX) n_jobs=-1 $(ARGS)
	$(PY) -m pipeline.evaluate model_path=data/models/$(MIX) dataset_dir=data/datasets/test_shift allow_config_differences=true

## score a saved model on a dataset -> data/evaluations/<model>-<dataset>/
evaluate: $(STAMP)
	$(PY) -m pipeline.evaluate $(ARGS)

## one run of a dataset in one figure -> data/show/<dataset>-run<N>.png, e.g.
## make show ARGS="dataset_dir=data/datasets/small run_id=3"
show: $(STAMP)
	$(PY) -m pipeline.show $(ARGS)

## change detection on repeated passages -> data/detection/<name>/ (docs/fleet.md: the datasets it reads)
detect: $(STAMP)
	$(PY) -m pipeline.detect $(ARGS)

## throughput benchmark -> data/bench/bench.json
bench: $(STAMP)
	$(PY) -m pipeline.bench $(ARGS)

## the claimed band against a 10x finer step (2 runs of small) -> data/bench/band_accuracy.json
band-accuracy: $(STAMP)
	$(PY) -m pipeline.bench band-accuracy $(or $(ARGS),dataset=small)

## mutation testing of physics, simulation and storage: mutmut on a seeded random sample of
## 1000 of its mutants, judged by the fast suite (MUTATION_BUDGET_S caps the run)
MUTATION_BUDGET_S ?= 5400
mutation: $(DEV_STAMP)
	rm -rf mutants
	$(PY) tests/mutation_sample.py
	-timeout $(MUTATION_BUDGET_S) $(VENV)/bin/mutmut run --max-children 2 $$(cat mutants/sample.txt)
	$(PY) tests/mutation_score.py mutants/sample.txt

clean-data:
	rm -rf data/validation data/datasets data/models data/evaluations data/detection data/bench outputs multirun logs mutants
