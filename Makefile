# The two user commands: `make validate` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: venv fmus validate test bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

fmus: $(STAMP)
	$(BIN)/flexlink build --out dist

validate: fmus
	$(BIN)/flexlink validate --dist dist --report report --junit report/junit.xml

test: $(STAMP)
	$(BIN)/pytest -q

bench: fmus
	$(BIN)/python bench/run.py

clean:
	rm -rf dist report build
