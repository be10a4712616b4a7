# The two commands of the README: `make demo` and `make test`.  Both create .venv on first use.
# `make docs` builds the documentation site into build/docs/ (index.html); `make test` does too.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: demo test docs bench install clean

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "pendubot needs Python >= 3.11")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	@touch $@

$(VENV)/.installed-docs: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	@touch $@ $(VENV)/.installed

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $@ $(VENV)/.installed $(VENV)/.installed-docs

install: $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/pendubot reproduce --out results

# Warnings are errors; -E re-reads every page, so a warning is never hidden by a cached build.
docs: $(VENV)/.installed-docs
	$(BIN)/python -m sphinx -W --keep-going -E -q -b html docs build/docs

# The browser tests need Debian's chromium: installed here when missing and we are root with
# apt-get (a no-op otherwise; without it those tests are skipped and say why).
test: $(VENV)/.installed-test
	@if ! command -v chromium >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		echo "installing chromium for the browser tests"; \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
		|| echo "could not install chromium: the browser tests will be skipped"; \
	fi
	$(MAKE) docs
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_steps.py
	cd benchmarks && ../$(BIN)/python bench_tools.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_open.py
	$(BIN)/python benchmarks/bench_envs.py
	$(BIN)/python benchmarks/bench_startup.py
	$(BIN)/python benchmarks/bench_serve.py
	$(BIN)/python benchmarks/bench_signals.py

clean:
	rm -rf $(VENV) results build src/*.egg-info .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +
