# The README's commands. Each creates .venv and installs the pinned set by itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast lint bench fuzz faults soak deps-graph bundle clean

DEMO_MAP    := rover_fw/assets/maps/aws_small_warehouse/map.yaml
DEMO_TARGET := a brown teddy bear
DEMO_TARGET_AT := south_blocks
DEMO_OUT    := out/demo

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[clip,sim,eval,dev]"
	@# graphviz's dot draws the state diagram (rover-fw diagram); installed here when root
	@command -v dot >/dev/null || { if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; \
	  then apt-get update -qq && apt-get install -y -qq graphviz >/dev/null \
	  || echo "warning: could not install graphviz; rover-fw diagram needs it"; \
	  else echo "note: install the Debian package graphviz (dot) for rover-fw diagram"; fi; }
	@# systemd-analyze checks the units rover-fw install writes (tests/deploy); same rule
	@command -v systemd-analyze >/dev/null || { if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; \
	  then apt-get update -qq && apt-get install -y -qq systemd >/dev/null \
	  || echo "warning: could not install systemd; the unit checks will skip"; \
	  else echo "note: install the Debian package systemd (systemd-analyze) for the unit checks"; fi; }
	touch $(STAMP)

# A simulated mission on the bundled AWS warehouse map, teddy bear placed at the map's
# "target" place; CLIP where weights exist, otherwise the (labelled) oracle.
demo: $(STAMP)
	$(BIN)/rover-fw sim --map $(DEMO_MAP) --target "$(DEMO_TARGET)" --perception auto \
	  --target-at $(DEMO_TARGET_AT) --out $(DEMO_OUT) --timeout 300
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

# Every parser fuzzed with 10000 inputs each (the suite runs 200); inputs that failed are kept
# in .hypothesis/ and tried first next time (docs/reliability.md)
fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(BIN)/python -m pytest tests/fuzz -m fuzz --timeout 3600 -q

# The fault matrix over whole simulated missions (docs/reliability.md): every fault, judged on
# the bus, the supervisor, the mission and the recording; writes the docs table to FAULT_TABLE.
# Mounts a small tmpfs for "disk full" (root only; skipped otherwise). FAULTS_RTF: sim speed.
FAULT_TABLE ?= out/faults/fault_matrix.md
faults: $(STAMP)
	FAULT_TABLE=$(FAULT_TABLE) $(BIN)/python -m pytest tests/e2e/test_fault_matrix.py \
	  -m "faults or slow" -q
	@echo "fault table: $(FAULT_TABLE)"

# Simulated missions back to back with random faults for SOAK_MINUTES (30), sampling RSS,
# threads, open files and the recorder queue; summary and plot in SOAK_OUT (docs/reliability.md)
SOAK_MINUTES ?= 30
SOAK_OUT ?= out/soak
soak: $(STAMP)
	$(BIN)/python -m tests.measure.soak --minutes $(SOAK_MINUTES) --out $(SOAK_OUT)

# The dependency picture of docs/architecture.md (Mermaid, and an SVG where dot exists)
deps-graph: $(STAMP)
	$(BIN)/python docs/tools/dependency_graph.py

# The offline install tarball for a rover (docs/deploying.md): make bundle ARCH=aarch64
# [CONFIG=rover.yaml] [MODELS=onnx-export-dir]; written to dist/
ARCH ?= $(shell uname -m)
bundle: $(STAMP)
	$(BIN)/rover-fw bundle --arch $(ARCH) --out dist $(if $(CONFIG),--config $(CONFIG)) \
	  $(if $(MODELS),--models $(MODELS))

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
