# The course's two commands; each does the set-up it needs first (scripts/course.py):
#   make lab    make .venv if needed, install environment.txt into it if it changed, check that
#               MuJoCo renders, then JupyterLab on notebooks/ (localhost)
#   make test   the same set-up, then the test suite
#   make lint   ruff check (the settings are in pyproject.toml)
# Extra arguments go through ARGS, e.g.  make test ARGS="-x tests/test_budgets.py"
# Without make (Windows):  py scripts\course.py lab   /   py scripts\course.py test
PYTHON ?= python3
ARGS ?=

.PHONY: help lab test setup lint

help:
	@echo "make lab     set up (.venv, pinned requirements, render check), then JupyterLab on notebooks/"
	@echo "make test    the same set-up, then the test suite (make test ARGS=\"-x tests/test_budgets.py\")"
	@echo "make setup   only the set-up"
	@echo "make lint    ruff check (settings in pyproject.toml)"

lab:
	@$(PYTHON) scripts/course.py lab $(ARGS)

test:
	@$(PYTHON) scripts/course.py test $(ARGS)

setup:
	@$(PYTHON) scripts/course.py setup

lint: setup
	@.venv/bin/ruff check .
