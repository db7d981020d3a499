# The two user commands: `make validate` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: venv system-packages fmus validate test bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

# Debian packages the native-FMU tests need: valgrind (memcheck of the C test host) and
# libtbb12 (the ecos co-simulation engine). Installed only when missing (needs root).
DEBIAN_PACKAGES := valgrind libtbb12
system-packages:
	dpkg -s $(DEBIAN_PACKAGES) >/dev/null 2>&1 || \
		(apt-get update -qq && apt-get install -y -qq $(DEBIAN_PACKAGES))

fmus: $(STAMP)
	$(BIN)/flexlink build --out dist

validate: fmus
	$(BIN)/flexlink validate --dist dist --report report --junit report/junit.xml

test: $(STAMP) system-packages
	$(BIN)/pytest -q

bench: fmus
	$(BIN)/python bench/run.py

clean:
	rm -rf dist report build
