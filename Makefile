# One-command entry points. Every target installs what is missing first (tools/install_deps.sh is idempotent).
# The catkin workspace lives in .ws/ (git-ignored): .ws/src/multi_arm_planner links back to this directory.
SHELL := /bin/bash
export PATH := /usr/bin:/bin:/usr/sbin:/sbin:$(PATH)
# The machine's default python3 is a pyenv build that cannot see Debian's ROS packages.
PYTHON := /usr/bin/python3
WS := $(CURDIR)/.ws
JOBS ?= 2
CATKIN := catkin_make -C $(WS) -DPYTHON_EXECUTABLE=$(PYTHON) -DCMAKE_BUILD_TYPE=Release -j$(JOBS)
SOURCE := source $(WS)/devel/setup.bash

.PHONY: deps build test bench clean

deps:
	@bash tools/install_deps.sh

$(WS)/src/multi_arm_planner:
	mkdir -p $(WS)/src
	ln -sfn $(CURDIR) $(WS)/src/multi_arm_planner

build: deps $(WS)/src/multi_arm_planner
	$(CATKIN)

# catkin_make run_tests exits 0 even when tests fail: the verdict comes from the junit files.
test: build
	rm -rf $(WS)/build/test_results
	$(SOURCE) && $(CATKIN) run_tests > $(WS)/run_tests.log 2>&1 || true
	@tail -n 40 $(WS)/run_tests.log
	@$(SOURCE) && catkin_test_results $(WS)/build/test_results > /dev/null; status=$$?; \
	  $(PYTHON) tools/test_summary.py $(WS)/build/test_results || status=1; \
	  exit $$status

bench: build
	$(SOURCE) && $(PYTHON) bench/state_check_benchmark
	$(SOURCE) && $(PYTHON) bench/rework_benchmark

clean:
	rm -rf $(WS)
