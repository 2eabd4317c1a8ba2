# `make demo` runs the main job, `make test` the tests, `make docs` builds the documentation site.
# Each creates .venv when missing, installs into it what that command needs and no more, and
# makes sure the Debian packages it needs are there (installing them when run as root, naming
# them otherwise):
#   demo: the package and the GL libraries for headless rendering;
#   test: also the test, ray, gym and docs extras, Graphviz (network diagrams), Chromium and its
#         driver (the report test), Xvfb and Tk (the Gymnasium window's test), socat and a C
#         compiler (the firmware tests: GRBL 1.1h built as grbl-sim from ../shared/peers);
#   docs: also the docs extra (MkDocs, Material, mkdocstrings) and Graphviz;
# and python3-venv where Python has no ensurepip.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEMO_PACKAGES := libegl1 libgl1-mesa-dri libopengl0
TEST_PACKAGES := $(DEMO_PACKAGES) graphviz chromium chromium-driver xvfb python3-tk socat \
	build-essential
DOCS_PACKAGES := $(DEMO_PACKAGES) graphviz
export MUJOCO_GL ?= egl
export NO_MKDOCS_2_WARNING := 1

.PHONY: demo test test-busy bench docs docs-assets setup setup-demo setup-docs system

# The main job: a short evolution (three populations, 20 generations, a few minutes) whose
# lines show fitness rising, then the best controller on fresh trials, with its video. It starts
# afresh in out/demo each time.
demo: setup-demo
	rm -rf out/demo
	$(BIN)/sagabot evolve --out out/demo --populations 3 --generations 20 --seed 1
	$(BIN)/sagabot replay out/demo

test: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q

# The suite beside a mixed load of two processes per core (720p video decoding, software-OpenGL
# rendering, busy-waiting and CPU-bound work: tests/busyload.py), as on a laptop that is busy.
test-busy: setup
	$(BIN)/python -m tests.busyload -- $(BIN)/python -m pytest -q

bench: setup-demo
	$(BIN)/sagabot bench world

# The documentation site, into site/ (ignored); --strict fails on a broken link, a missing page
# or an API reference that does not resolve.
docs: setup-docs
	$(BIN)/mkdocs build --strict

# The figures and tables the pages show, from the project's own commands (a few minutes): the
# analysis of examples/evolved, the README's picture, the reproduction's table from its numbers.
docs-assets: setup-docs
	$(BIN)/python docs/tools/assets.py

setup: $(VENV)/.installed-test
setup-demo: $(VENV)/.installed-demo
setup-docs: $(VENV)/.installed-docs

$(VENV)/.installed-demo: pyproject.toml
	@$(MAKE) --no-print-directory system PACKAGES="$(DEMO_PACKAGES)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e .
	touch $@

$(VENV)/.installed-docs: pyproject.toml
	@$(MAKE) --no-print-directory system PACKAGES="$(DOCS_PACKAGES)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[docs]'
	touch $@ $(VENV)/.installed-demo

$(VENV)/.installed-test: pyproject.toml
	@$(MAKE) --no-print-directory system PACKAGES="$(TEST_PACKAGES)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[test,ray,gym,docs]'
	touch $@ $(VENV)/.installed-demo $(VENV)/.installed-docs

system:
	@missing=""; for p in $(PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	test -x $(BIN)/python || $(PYTHON) -c "import ensurepip" 2>/dev/null || missing="$$missing python3-venv"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else \
	    echo "sagabot needs Debian packages:$$missing"; \
	    echo "install them with: sudo apt-get install$$missing"; exit 1; \
	  fi; \
	fi
