# Set-up and entry points. `make demo` and `make test` do all set-up on a fresh clone.
SHELL := /bin/bash
VENV ?= .venv
# lerobot 0.6 needs Python 3.12; the pyenv-managed interpreter is used when the shim is not active.
PYTHON312 ?= $(shell for p in python3.12 /root/.pyenv/versions/3.12*/bin/python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12; do \
	if command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then echo $$p; break; fi; done)
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export HF_HUB_OFFLINE := 1
export HF_DATASETS_OFFLINE := 1
# sam2's optional CUDA extension only speeds up mask post-processing; skip compiling it.
export SAM2_BUILD_CUDA := 0

.PHONY: install demo test clean browser

$(STAMP): pyproject.toml
	@test -n "$(PYTHON312)" || { echo "error: python3.12 not found (lerobot 0.6 requires Python 3.12)"; exit 2; }
	@test -x $(PY) || $(PYTHON312) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,ray,view]'
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/r2rdreamer demo --out demo_output

# The report page's browser test needs Chromium (Debian's package); installed where this can.
browser:
	@command -v chromium >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && \
		apt-get update -qq >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1; } || \
		echo "note: no Chromium could be installed; the report page's browser test will skip"

# Two test processes (whole files each, so a file's shared set-up runs once) with one thread per
# library each: two processes of two threads on two cores run slower than one.
TEST_WORKERS ?= 2
test: $(STAMP) browser
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=25

clean:
	rm -rf $(VENV) demo_output
