# Two commands on a fresh machine: `make demo` and `make test`.
# Each creates .venv (Python 3.11) and installs the pinned dependencies on first use.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean urdf

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) launch/demo.py

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup

bench: $(STAMP)
	$(PY) bench/model.py

urdf: $(STAMP)
	$(PY) -m nbt_model.urdf_gen --out urdf/nbt.urdf

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
