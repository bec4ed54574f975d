# Two commands a new user needs: `make demo` and `make test`. Both create .venv on first use;
# `make test` first installs the system libraries the extras load (root with apt), or prints the
# one command that does.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.pushgrasp-installed
# TORCH=cpu installs PyTorch's CPU build first (PyTorch's own index), which keeps the ~4 GB of
# CUDA and Triton wheels that PyPI's default torch brings out of .venv.
TORCH ?=
TORCH_CPU_INDEX := https://download.pytorch.org/whl/cpu

.PHONY: demo test lint bench install clean system-libs

# system library (as ldconfig lists it) -> the Debian/Ubuntu package that provides it:
# pyrealsense2 (test extra) loads libusb-1.0; MuJoCo renders headless through EGL
SYSTEM_LIBS := libusb-1.0.so.0=libusb-1.0-0 libEGL.so.1=libegl1 libGL.so.1=libgl1
LDCONFIG ?= $(shell command -v ldconfig || echo /sbin/ldconfig)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(if $(filter cpu,$(TORCH)),$(PY) -m pip install torch torchvision --index-url $(TORCH_CPU_INDEX))
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m pushgrasp.apps.demo

system-libs:
	@missing=""; for pair in $(SYSTEM_LIBS); do \
	  $(LDCONFIG) -p 2>/dev/null | grep -q "$${pair%%=*}" || missing="$$missing $${pair#*=}"; \
	done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing system libraries:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq$$missing; \
	else \
	  echo "missing system libraries; install them with: sudo apt-get install -y$$missing"; \
	fi

test: $(STAMP) system-libs
	$(PY) -m pytest -q tests

# pyright checks all of pushgrasp/ (pyproject.toml's [tool.pyright] include); --pythonpath gives
# it this .venv, PYRIGHT_PYTHON_IGNORE_WARNINGS skips the wrapper's look-up of a newer release on
# PyPI, so lint runs offline.
lint: $(STAMP)
	$(VENV)/bin/ruff check pushgrasp tests docs/results/scripts examples
	PYRIGHT_PYTHON_IGNORE_WARNINGS=1 $(VENV)/bin/pyright --pythonpath $(PY)

bench: $(STAMP)
	$(VENV)/bin/pushgrasp-bench suite=all

clean:
	rm -rf build dist *.egg-info outputs multirun
