# wgpu-illum: the two commands.  Each does all set-up by itself (Vulkan driver, .venv, package).
#   make demo   render assets/scenes/default.toml to out/default.png and print its path
#   make test   run the whole test suite
SHELL := /bin/bash
VENV := .venv
STAMP := $(VENV)/.installed
export XDG_RUNTIME_DIR ?= /tmp

.PHONY: demo test setup clean

demo: $(STAMP)
	@mkdir -p out
	$(VENV)/bin/wgpu-illum render assets/scenes/default.toml -o out/default.png

test: $(STAMP)
	$(VENV)/bin/python -m pytest -q

setup: $(STAMP)

$(STAMP): pyproject.toml tools/setup.sh
	bash tools/setup.sh

clean:
	rm -rf $(VENV) out .pytest_cache
