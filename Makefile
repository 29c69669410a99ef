# The README's commands. Each creates .venv and installs the pinned set by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast lint bench deps-graph clean

DEMO_MAP    := rover_fw/assets/maps/aws_small_warehouse/map.yaml
DEMO_TARGET := a brown teddy bear
DEMO_OUT    := out/demo

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[clip,sim,dev]"
	@# graphviz's dot draws the state diagram (rover-fw diagram); installed here when root
	@command -v dot >/dev/null || { if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; \
	  then apt-get update -qq && apt-get install -y -qq graphviz >/dev/null \
	  || echo "warning: could not install graphviz; rover-fw diagram needs it"; \
	  else echo "note: install the Debian package graphviz (dot) for rover-fw diagram"; fi; }
	touch $(STAMP)

# A simulated mission on the bundled AWS warehouse map, teddy bear placed at the map's
# "target" place; CLIP where weights exist, otherwise the (labelled) oracle.
demo: $(STAMP)
	$(BIN)/rover-fw sim --map $(DEMO_MAP) --target "$(DEMO_TARGET)" --perception auto \
	  --out $(DEMO_OUT) --timeout 300
	@echo "demo report: $(DEMO_OUT)/report.md"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m pytest tests/bench --benchmark-only --benchmark-enable

# The dependency picture of docs/architecture.md (Mermaid, and an SVG where dot exists)
deps-graph: $(STAMP)
	$(BIN)/python docs/tools/dependency_graph.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
