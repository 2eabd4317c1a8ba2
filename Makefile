# The two commands of the README: `make demo` runs the main job, `make test` the tests.
# Each creates .venv when missing, installs the project into it, and makes sure the Debian
# packages it needs are there: the GL libraries for headless rendering, Graphviz for network
# diagrams, Chromium and its driver for the report test, Xvfb and Tk for the test of the Gymnasium
# environment's window, socat and a C compiler for the firmware tests (GRBL 1.1h built as
# grbl-sim from ../shared/peers), and python3-venv where Python has no ensurepip (installing them
# when run as root, naming them otherwise).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SYSTEM_PACKAGES := libegl1 libgl1-mesa-dri libopengl0 graphviz chromium chromium-driver xvfb python3-tk \
	socat build-essential
export MUJOCO_GL ?= egl

.PHONY: demo test test-busy bench setup system

# The main job: a short evolution (three populations, 20 generations, a few minutes) whose
# lines show fitness rising, then the best controller on fresh trials, with its video. It starts
# afresh in out/demo each time.
demo: setup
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

bench: setup
	$(BIN)/sagabot bench world

setup: system $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[test,ray,gym]'
	touch $@

system:
	@missing=""; for p in $(SYSTEM_PACKAGES); do \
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
