# Two commands from a fresh machine:  make demo   |   make test
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: install demo test lint bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

install: $(VENV)/.installed

demo: install
	$(PY) -m ppo_mjx.train --preset demo --out runs/demo --video runs/demo/pendulum.mp4

test: install
	$(PY) -m pytest -n 2 --dist loadfile  # two workers, one test file each: CI has 2 cores

lint: install  # ruff (config in pyproject.toml): the lint rules, and the tree formatted
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

bench: install  # e.g. make bench ARGS=--quick
	$(PY) -m experiments.bench $(ARGS)

clean:
	rm -rf $(VENV) runs
