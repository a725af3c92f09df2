# Two commands on a fresh machine:
#   make demo   install into .venv and run `diffuseloco demo` on the shipped checkpoint
#   make test   install into .venv and run lint + the whole test suite (what CI runs)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install system-deps demo test lint format bench compose-smoke clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	# A registry download cut off part-way fails pip after 5 resumes (CI lost one that way: a 54.8 MB
	# wheel stuck at 44.6 MB); more resumes, then the whole step again (finished wheels are cached).
	for attempt in 1 2 3; do \
	    $(PY) -m pip install -q --retries 10 --upgrade pip && break; \
	    [ $$attempt = 3 ] && exit 1; echo "pip upgrade failed (try $$attempt of 3); again in 15 s"; sleep 15; \
	done
	# torch==2.13.0 is pinned in pyproject (a CPU wheel on this machine); never let it float.
	for attempt in 1 2 3; do \
	    $(PY) -m pip install -q --retries 10 --resume-retries 50 -e '.[dev]' && break; \
	    [ $$attempt = 3 ] && exit 1; echo "pip install failed (try $$attempt of 3); again in 15 s"; sleep 15; \
	done
	touch $(STAMP)

install: $(STAMP)

# Debian packages for offscreen rendering (video) and the headless-browser test of the web page.
system-deps:
	bash scripts/install_system_deps.sh

demo: install
	$(VENV)/bin/diffuseloco demo

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: install
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

test: install system-deps lint
	$(PY) -m pytest

bench: install
	$(PY) -m bench.inference --json bench/results/inference.json

# A real `docker compose up` on this machine (root; installs and starts a Docker engine if needed,
# builds stand-in base images when Docker Hub is out of reach). Not part of `make test`: see
# deploy/README.md, "Stand-in base images".
compose-smoke: install
	bash scripts/compose_smoke.sh

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
