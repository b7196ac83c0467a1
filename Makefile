# APRIL workspace: `make demo` runs the main job, `make test` runs every test and ruff.
# Both set up everything on first use (README, "Set-up"); later runs reuse it.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c

# The one place the DDS settings live (discovery stays on loopback).
include config/ros.env
export ROS_AUTOMATIC_DISCOVERY_RANGE RMW_IMPLEMENTATION
ROS_DOMAIN_ID ?= 0
export ROS_DOMAIN_ID

VENV ?= .venv
SOURCES := $(shell find src -type f -not -path '*/__pycache__/*') colcon.meta

ifeq ($(ROS_DISTRO),jazzy)
# A full ROS 2 Jazzy install is sourced (/opt/ros/jazzy): build against it, no venv.
PREREQ :=
ENV := true
else
PREREQ := $(VENV)/.april-ready
ENV := source $(VENV)/bin/activate && export CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) \
	AMENT_PREFIX_PATH=$(CURDIR)/$(VENV)
endif
WS := $(ENV) && source install/setup.bash

.PHONY: all venv build test lint demo tour benchmark bench mutation clean lock
all: build

venv: $(PREREQ)

$(VENV)/.april-ready: requirements.txt requirements-lock.txt scripts/setup_venv.sh \
		scripts/fix_wheel_includes.py tools/april_cli/pyproject.toml
	scripts/setup_venv.sh $(VENV)
	touch $@

build: install/.april-built

# The Python packages are built afresh each time (a second each), so that a module removed
# from src/ does not live on in build/ or install/; april_interfaces keeps its build.
PY_PACKAGES := $(filter-out april_interfaces,$(notdir $(wildcard src/april_*)))

install/.april-built: $(PREREQ) $(SOURCES)
	rm -rf $(addprefix build/,$(PY_PACKAGES)) $(addprefix install/,$(PY_PACKAGES))
	$(ENV) && colcon build --event-handlers console_cohesion- summary+
	touch $@

lint: $(PREREQ)
	$(ENV) && ruff check .

test: build lint
	$(WS) && python -m pytest

demo: build
	$(WS) && scripts/demo.sh

tour: build
	$(WS) && scripts/tour.sh

benchmark: build
	$(WS) && python -m pytest benchmarks --benchmark-only -p no:cacheprovider

# Every figure against its goal: docs/benchmarks.md and benchmarks/results.json (about 20
# min here; QUICK=1 the same tables at smaller n, about 6). BENCH_ARGS="--scheduler tcp://H:P"
# runs the trials on a Dask cluster (april_bringup.trials), "--jobs N" on N local
# processes, "--tables T --merge" table T again into the last results.
bench: build
	$(WS) && python benchmarks/bench.py $(if $(QUICK),--quick) $(BENCH_ARGS)

# Mutation testing of the pure cores (scripts/mutation.py; about an hour on 2 cores).
# MODULES=april_control/compliance.py or a package limits it.
mutation: build
	$(WS) && python scripts/mutation.py $(MODULES)

# Regenerate the lock from requirements.txt in a scratch venv.
lock:
	rm -rf /tmp/april-lock-venv && python3 -m venv /tmp/april-lock-venv
	/tmp/april-lock-venv/bin/pip install -q -r requirements.txt 2>/dev/null
	{ sed -n '1,3p' requirements-lock.txt; /tmp/april-lock-venv/bin/pip freeze; } \
		> requirements-lock.txt.new && mv requirements-lock.txt.new requirements-lock.txt

clean:
	rm -rf build install log
