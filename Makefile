# Two commands a new user needs: `make demo` and `make test`. Both create .venv on first use.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.pushgrasp-installed
# TORCH=cpu installs PyTorch's CPU build first (PyTorch's own index), which keeps the ~4 GB of
# CUDA and Triton wheels that PyPI's default torch brings out of .venv.
TORCH ?=
TORCH_CPU_INDEX := https://download.pytorch.org/whl/cpu

.PHONY: demo test lint bench install clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(if $(filter cpu,$(TORCH)),$(PY) -m pip install torch torchvision --index-url $(TORCH_CPU_INDEX))
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m pushgrasp.apps.demo

test: $(STAMP)
	$(PY) -m pytest -q tests

# pyright checks the paths listed in pyproject.toml's [tool.pyright] include (the list grows to
# all of pushgrasp/); --pythonpath gives it this .venv, PYRIGHT_PYTHON_IGNORE_WARNINGS skips the
# wrapper's look-up of a newer release on PyPI, so lint runs offline.
lint: $(STAMP)
	$(VENV)/bin/ruff check pushgrasp tests docs/results/scripts
	PYRIGHT_PYTHON_IGNORE_WARNINGS=1 $(VENV)/bin/pyright --pythonpath $(PY)

bench: $(STAMP)
	$(VENV)/bin/pushgrasp-bench suite=all

clean:
	rm -rf build dist *.egg-info outputs multirun
