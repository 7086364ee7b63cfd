# wgpu-illum: the two commands.  Each does all set-up by itself (Vulkan driver, .venv, package).
#   make demo   render assets/scenes/default.toml to out/default.png and print its path
#   make test   run the whole test suite
SHELL := /bin/bash
VENV := .venv
STAMP := $(VENV)/.installed
export XDG_RUNTIME_DIR ?= /tmp

.PHONY: demo test test-quick setup clean fuzz bench bench-scaling bake-demo

demo: $(STAMP)
	@mkdir -p out
	$(VENV)/bin/wgpu-illum render assets/scenes/default.toml -o out/default.png

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

# the quick loop: everything but the tests marked slow (see tests/conftest.py)
test-quick: $(STAMP)
	$(VENV)/bin/python -m pytest -q -m "not slow"

# not part of the suite: long fuzzing (10^4+ cases) and the benchmark (with its optional peers)
fuzz: $(STAMP)
	$(VENV)/bin/python -m wgpu_illum.testing.fuzz --cases 10000 --isolate --time-limit 30

bench: $(STAMP)
	$(VENV)/bin/pip install -q -e '.[bench]'
	@dpkg -s libosmesa6 >/dev/null 2>&1 || apt-get install -y -qq libosmesa6 >/dev/null 2>&1 || echo "no libosmesa6: the Mesa GL peer is skipped"
	$(VENV)/bin/wgpu-illum bench --repeat 3

# cost and memory against pixels x lights (Phong) and vertices x lights (Gouraud), with the peers (~10 min)
bench-scaling: $(STAMP)
	$(VENV)/bin/pip install -q -e '.[bench]'
	@dpkg -s libosmesa6 >/dev/null 2>&1 || apt-get install -y -qq libosmesa6 >/dev/null 2>&1 || echo "no libosmesa6: the Mesa GL peer is skipped"
	$(VENV)/bin/wgpu-illum bench --sweep scaling

# the Cornell box baked by radiosity, then rendered with its light maps (README: "Baking light maps")
bake-demo: $(STAMP)
	@mkdir -p out
	$(VENV)/bin/wgpu-illum bake assets/scenes/cornell.toml -o out/cornell
	$(VENV)/bin/wgpu-illum render out/cornell/baked.toml -o out/cornell.png

setup: $(STAMP)

$(STAMP): pyproject.toml tools/setup.sh
	bash tools/setup.sh

clean:
	rm -rf $(VENV) out .pytest_cache
