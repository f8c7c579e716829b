# One-command entry points. Every target installs what is missing first (tools/install_deps.sh is idempotent).
# The catkin workspace lives in .ws/ (git-ignored): .ws/src/multi_arm_planner holds a link to each entry of this
# directory but .ws and .git (tools/link_source_space.sh; no link back to this directory, which would be a loop).
SHELL := /bin/bash
export PATH := /usr/bin:/bin:/usr/sbin:/sbin:$(PATH)
# The machine's default python3 is a pyenv build that cannot see Debian's ROS packages.
PYTHON := /usr/bin/python3
WS := $(CURDIR)/.ws
JOBS ?= 2
CATKIN := catkin_make -C $(WS) -DPYTHON_EXECUTABLE=$(PYTHON) -DCMAKE_BUILD_TYPE=Release -j$(JOBS)
SOURCE := source $(WS)/devel/setup.bash

.PHONY: deps source-space build test bench bench-baseline demo clean

deps:
	@bash tools/install_deps.sh

# Every build: top-level entries added or removed since the last one get (or lose) their link.
source-space:
	@bash tools/link_source_space.sh $(CURDIR) $(WS) multi_arm_planner

build: deps source-space
	$(CATKIN)

# catkin_make run_tests exits 0 even when tests fail: the verdict comes from the junit files.
test: build
	rm -rf $(WS)/build/test_results
	$(SOURCE) && $(CATKIN) run_tests > $(WS)/run_tests.log 2>&1 || true
	@tail -n 40 $(WS)/run_tests.log
	@$(SOURCE) && catkin_test_results $(WS)/build/test_results > /dev/null; status=$$?; \
	  $(PYTHON) tools/test_summary.py $(WS)/build/test_results || status=1; \
	  exit $$status

# The main job: the simulated cell harvests a scenario (SCENARIO=path for another one; format in docs/demo.md).
SCENARIO ?= config/scenarios/harvest.yaml
demo: build
	$(SOURCE) && $(PYTHON) scripts/demo --scenario $(SCENARIO) --output $(CURDIR)/demo_output

bench: build bench-baseline
	$(SOURCE) && $(PYTHON) bench/state_check_benchmark
	$(SOURCE) && $(PYTHON) bench/mesh_benchmark
	$(SOURCE) && $(PYTHON) bench/rework_benchmark
	$(SOURCE) && $(BASELINE_VENV)/bin/python bench/motion_benchmark
	$(SOURCE) && $(PYTHON) bench/e2e_benchmark
	$(SOURCE) && $(PYTHON) bench/throughput_benchmark
	$(SOURCE) && $(PYTHON) bench/timing_benchmark
	$(SOURCE) && $(PYTHON) bench/soak
	$(SOURCE) && $(PYTHON) bench/scale_benchmark

# OMPL's own Python bindings with python-fcl, for the rework benchmark's comparison, and Ruckig for the motion
# benchmark's: pinned PyPI wheels in a venv
# that sees Debian's ROS and numpy (--no-deps: nothing replaces Debian's numpy).
BASELINE_VENV := $(WS)/venv-baseline
$(BASELINE_VENV)/.installed: bench/requirements-baseline.txt
	$(PYTHON) -m venv --system-site-packages $(BASELINE_VENV)
	$(BASELINE_VENV)/bin/pip install --no-deps --require-hashes -r bench/requirements-baseline.txt
	touch $@

bench-baseline: build $(BASELINE_VENV)/.installed
	$(SOURCE) && $(BASELINE_VENV)/bin/python bench/ompl_python_baseline

clean:
	rm -rf $(WS)
