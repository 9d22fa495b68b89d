# biped_mj: `make run` is the main job, `make test` the test suite. Both bootstrap .venv.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip 'setuptools>=70.1'
	$(VENV)/bin/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# the committed layout: figures, videos and data in renders/, the report at the top level
run: $(STAMP)
	$(VENV)/bin/biped-mj all --out renders --report REPRODUCTION.md

test: $(STAMP)
	$(VENV)/bin/python -m pytest

lint: $(STAMP)
	$(VENV)/bin/python -m pip install --quiet ruff
	$(VENV)/bin/ruff check biped_mj controllers tests

bench: $(STAMP)
	$(VENV)/bin/biped-mj bench

clean:
	rm -rf $(VENV) .pytest_cache
