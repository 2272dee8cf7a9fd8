# One entry point for a fresh machine: `make demo` (main job), `make test` (tests).
# Creates .venv if missing and installs the ROS 2 wheels and the project into it;
# a second run only re-installs when requirements.txt or setup.py changed.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tp_promp_ros-installed
# Keep every test run's DDS traffic on this host and its logs in the tree.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_LOG_DIR ?= $(CURDIR)/.ros_log
# The core's matrices are small: one BLAS thread per process avoids the stalls
# multithreaded OpenBLAS shows when processes share the cores (tests, nodes).
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: setup demo test bench
setup: $(STAMP)

$(STAMP): requirements.txt setup.py
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $@

demo: $(STAMP)
	$(PY) -m tp_promp_ros.examples.pipeline_demo --out out

# Four workers on two cores: much of the suite waits on real time (node start-ups, DDS discovery,
# replays at their recorded pace), which left the cores idle a quarter of a two-worker run
# (fresh clone, quiet machine: 153 - 170 s with 2 workers, 122 - 137 s with 3, 100 - 121 s with 4).
# Each worker has its own ROS domain (test/conftest.py); a test file stays on one worker.
# Bytecode is written even where PYTHONDONTWRITEBYTECODE is set (as on the CI machines): every
# node process the suite starts compiled the package again, and every worker rewrote every test
# module's asserts (from a tree without bytecode, load 1 - 3: 142 s and 244 s of CPU; with it
# 113 - 124 s and 198 - 205 s, the first run as fast as the next).
test: $(STAMP)
	PYTHONDONTWRITEBYTECODE= timeout -k 10 2400 $(PY) -m pytest -q -p no:cacheprovider -n 4 \
		--dist loadfile

bench: $(STAMP)  # the core speed and accuracy figures of the README table
	$(PY) bench/bench_core.py
	$(PY) bench/bench_extrapolation.py
