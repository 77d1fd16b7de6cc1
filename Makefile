# skysense: the two commands a new user needs are `make demo` and `make test`.
# Both set up .venv themselves (torch pinned to the build this machine installs from disk).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.skysense-installed
DEMO_OUT ?= demo-out
SITE   ?= site

.PHONY: setup test test-all test-runtime lint demo bench docs clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "torch==2.14.1" "torchvision==0.29.1"
	$(PY) -m pip install --quiet -e ".[train,dev,docs]"
	touch $(STAMP)

# The runtime-only job and the docs first, side by side (each keeps one core busy), so pytest's
# summary stays the closing line CI reads. tests/docs/ checks the site `docs` built
# (SKYSENSE_SITE_DIR) without building it again.
test: setup
	PYTHON=$(PYTHON) bash .ci/runtime_only.sh & rt=$$!; \
	$(MAKE) --no-print-directory docs; docs=$$?; wait $$rt && test $$docs -eq 0
	SKYSENSE_SITE_DIR=$(SITE) NO_ALBUMENTATIONS_UPDATE=1 $(PY) -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder

# The documentation site, offline and strict (mkdocs.yml): a broken link, a missing page or a
# docstring the API generator cannot parse fails it. Open $(SITE)/index.html.
docs: setup
	NO_MKDOCS_2_WARNING=1 NO_ALBUMENTATIONS_UPDATE=1 $(VENV)/bin/mkdocs build --strict --quiet --site-dir $(SITE)

# The runtime alone in a venv of its own, torch unimportable: data check, segment, run.
test-runtime: setup
	PYTHON=$(PYTHON) bash .ci/runtime_only.sh

test-all: setup
	NO_ALBUMENTATIONS_UPDATE=1 $(PY) -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder -m "slow or not slow"

lint: setup
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/lint-imports --no-cache --no-logo .importlinter

demo: setup
	NO_ALBUMENTATIONS_UPDATE=1 $(VENV)/bin/skysense demo --out $(DEMO_OUT)

bench: setup
	NO_ALBUMENTATIONS_UPDATE=1 $(PY) benchmarks/run_all.py

clean:
	rm -rf $(DEMO_OUT) $(SITE) .pytest_cache
