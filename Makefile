# biped_mj: `make run` is the main job, `make test` the test suite. Both bootstrap .venv.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean collocated-gaits consistent-gaits gain-sweep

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

# the built-in collocated gaits (biped_mj/gait/builtin/collocated_{i,ii}.json): solved from
# paper and refined (biped_mj.app.commands.collocated_builtin_cmd); the speed family's are
# `biped-mj gait family --robot R --speeds 1.5:4.5:0.25 --out DIR --overwrite-builtin`
collocated-gaits: $(STAMP)
	$(VENV)/bin/python -c "from biped_mj.app.commands import collocated_builtin_cmd as c; c()"

# the built-in consistent gaits (biped_mj/gait/builtin/consistent_{i,ii}.json): the paper's
# motion made physically consistent, `biped-mj gait optimize --robot R --cost tracking --from
# paper`'s solve, refined and polished to an exact periodic orbit as the collocated ones are
consistent-gaits: $(STAMP)
	$(VENV)/bin/python -c "from biped_mj.app.commands import collocated_builtin_cmd as c; c(cost='tracking')"

# the tracker's gain sweep (biped_mj.analysis.gain_sweep): the baseline suite once unscaled
# and once per gain x factor 0.7, 1.3, both robots; about 35 min on 2 cores
gain-sweep: $(STAMP)
	for r in i ii; do $(VENV)/bin/biped-mj robustness --robot $$(echo $$r | tr a-z A-Z) \
	  --gait collocated --sweep baseline --gain-sweep 0.7,1.3 --out docs/gain_sweep/robot_$$r \
	  || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache
