# The two commands of the README. Each creates (once) and reuses the virtual environment .venv.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.kirin-installed

.PHONY: demo test env clean-env

$(STAMP): requirements.txt pyproject.toml
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -r requirements.txt
	$(VENV)/bin/python -m pip install --quiet --no-deps -e .
	@touch $(STAMP)

env: $(STAMP)

## make demo: the main job on the shipped defaults → out/kirin_demo.glb (+ picture)
demo: $(STAMP)
	$(VENV)/bin/kirin demo --out out --overwrite

## make test: the whole test suite (core, headless bpy)
test: $(STAMP)
	$(VENV)/bin/python -m pytest -q -p no:cacheprovider

clean-env:
	rm -rf $(VENV)
