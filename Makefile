# `make demo` and `make test` each create .venv (Python 3.12) when it is missing, install, then run.
VENV := .venv
PY := $(VENV)/bin/python
# python3.12 on PATH, else a pyenv-installed 3.12 (pyenv shims refuse versions that are not selected).
PYTHON312 ?= $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12*/bin/python3.12; do \
	$$p -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null && { echo $$p; break; }; done)
# Small pretrained weights (MobileNetV2, MiniLM) come from the standard caches; ../shared/offline
# pre-populates them here. A user with internet leaves these unset and downloads as usual.
OFFLINE_CACHE := $(abspath ../shared/offline)
ifneq ($(wildcard $(OFFLINE_CACHE)/torch),)
export TORCH_HOME ?= $(OFFLINE_CACHE)/torch
export HF_HUB_CACHE ?= $(OFFLINE_CACHE)/hf/hub
export HF_HUB_OFFLINE ?= 1
endif
export MUJOCO_GL ?= egl
PYTEST_ARGS ?=

.PHONY: install demo test lint clean

$(VENV)/.installed: pyproject.toml
	@test -n "$(PYTHON312)" || { echo "Python 3.12 not found: install it or set PYTHON312=/path/to/python3.12"; exit 1; }
	test -x $(PY) || $(PYTHON312) -m venv $(VENV)
	$(PY) -m pip install -q -U pip
	$(PY) -m pip install -e '.[dev]'
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/neon demo

test: install
	$(PY) -m pytest -q --durations=25 $(PYTEST_ARGS)

lint: install
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

clean:
	rm -rf $(VENV) outputs
