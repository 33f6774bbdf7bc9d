# pedsem_ros — the two commands of the README:
#   make test   set up .venv (if needed), lint (ruff), type-check (mypy; both configured in
#               pyproject.toml) and run the whole test suite
#   make demo   set up .venv (if needed) and run the main job on the bundled demo data
# Set-up is incremental: stamp files record what is installed, so a second run reinstalls nothing.

SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PREFIX := $(abspath $(VENV))
SHARE := $(PREFIX)/share/pedsem_ros
DEMO_OUT ?= demo_output
PYTEST_ARGS ?=

# ament_index_python finds pedsem_ros (and the ROS message packages) under the venv prefix.
export AMENT_PREFIX_PATH := $(PREFIX)
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONUNBUFFERED := 1

.PHONY: setup test demo bench clean distclean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(VENV)/.deps-installed: requirements.txt | $(PY)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt
	touch $@

# The code is installed editable (source edits need no reinstall); the share directory and the
# ament index marker, which `pip install -e` does not install, are linked into the venv prefix.
# pip's editable install puts the console scripts in bin/ (setup.cfg's script_dir, where
# `ros2 run` looks, is for a colcon install): each is linked into lib/pedsem_ros/, or the other
# way round when an install put it there; a dangling link an older Makefile left is removed first.
SCRIPTS := pedsem detector_node tracker_node global_frame_node aggregator_node activity_learner_node semantic_mapper_node

$(VENV)/.pkg-installed: setup.py setup.cfg package.xml $(VENV)/.deps-installed
	for s in $(SCRIPTS); do if [ -L $(PREFIX)/bin/$$s ] && [ ! -e $(PREFIX)/bin/$$s ]; then rm $(PREFIX)/bin/$$s; fi; done
	$(PY) -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e .
	mkdir -p $(SHARE) $(PREFIX)/share/ament_index/resource_index/packages
	ln -sfn $(CURDIR)/package.xml $(SHARE)/package.xml
	ln -sfn $(CURDIR)/config $(SHARE)/config
	ln -sfn $(CURDIR)/models $(SHARE)/models
	cp resource/pedsem_ros $(PREFIX)/share/ament_index/resource_index/packages/pedsem_ros
	mkdir -p $(PREFIX)/lib/pedsem_ros
	for s in $(SCRIPTS); do \
	  if [ -f $(PREFIX)/bin/$$s ] && [ ! -L $(PREFIX)/bin/$$s ]; then ln -sfn ../../bin/$$s $(PREFIX)/lib/pedsem_ros/$$s; \
	  elif [ -f $(PREFIX)/lib/pedsem_ros/$$s ] && [ ! -L $(PREFIX)/lib/pedsem_ros/$$s ]; then ln -sfn ../lib/pedsem_ros/$$s $(PREFIX)/bin/$$s; fi; \
	done
	touch $@

setup: $(VENV)/.pkg-installed

test: setup
	$(VENV)/bin/ruff check --no-cache pedsem_ros test bench
	$(VENV)/bin/mypy
	$(PY) -m pytest -q $(PYTEST_ARGS)

demo: setup
	$(PY) -m pedsem_ros.cli.main demo --out $(DEMO_OUT)

bench: setup
	$(PY) bench/run_all.py

clean:
	rm -rf $(DEMO_OUT) .pytest_cache build *.egg-info

distclean: clean
	rm -rf $(VENV)
