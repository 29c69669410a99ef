# The README's commands. Each creates .venv and installs the pinned set by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test test-fast lint bench clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[clip,sim,dev]"
	@# graphviz's dot draws the state diagram (rover-fw diagram); installed here when root
	@command -v dot >/dev/null || { if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; \
	  then apt-get update -qq && apt-get install -y -qq graphviz >/dev/null \
	  || echo "warning: could not install graphviz; rover-fw diagram needs it"; \
	  else echo "note: install the Debian package graphviz (dot) for rover-fw diagram"; fi; }
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m pytest tests/bench --benchmark-only --benchmark-enable

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
