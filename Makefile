PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test,sweep,parquet,control,networkx]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/cdr-design configs/yf22.yaml
	$(BIN)/cdr-verify gains.json --plots figures/

test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) gains.json figures build *.egg-info

bench: $(STAMP)
	$(BIN)/python bench/bench.py
