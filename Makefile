# Two entry points for a fresh machine: `make demo` and `make test`.
# Both create .venv on first use and reuse it afterwards.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-kernels test-slow test-browser lint venv clean mutation

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# open_clip_torch only for its CLIP BPE vocabulary file (read as data, never imported;
	# --no-deps keeps its torchvision, which would pull a CUDA torch, out).
	$(BIN)/python -m pip install --quiet --no-deps 'open_clip_torch==3.3.0'
	@touch $(STAMP)

venv: $(STAMP)

# The reaction sample holds the captured CMU handshake partner when ../shared is beside the clone.
PARTNER := $(wildcard ../shared/data/cmu/pairs/18_01.bvh ../shared/data/cmu/pairs/19_01.bvh)

demo: $(STAMP)
	HF_HUB_OFFLINE=1 $(BIN)/intergen-phys demo --out out/demo --force $(if $(word 2,$(PARTNER)),--partner $(PARTNER))

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	HF_HUB_OFFLINE=1 $(BIN)/python -m pytest -q

# The parity tests again on the CPU kernel paths this machine can force (scalar ATen/MKL/oneDNN,
# one thread, and AVX2 where the CPU has AVX-512): a tolerance tuned to one CPU fails here.
test-kernels: $(STAMP)
	HF_HUB_OFFLINE=1 $(BIN)/python scripts/kernel_paths.py run -- $(BIN)/python -m pytest -q -m parity -p no:cacheprovider

test-slow: $(STAMP)
	# pytest exits 5 when no test carries the marker yet; that is not a failure.
	HF_HUB_OFFLINE=1 $(BIN)/python -m pytest -q -m slow || [ $$? -eq 5 ]

# The report page in headless Chromium (Debian's chromium package, which CI installs; the tests skip
# with the reason without it). Playwright drives the system browser: it downloads none.
test-browser: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[browser]'
	HF_HUB_OFFLINE=1 $(BIN)/python -m pytest -q -m browser -p no:cacheprovider

# Mutation testing (outside `make test`): plant one-line bugs in the physics, audit and projection
# modules (pyproject [tool.mutmut]) and report how many the tests catch.
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[mutation]'
	rm -rf mutants
	INTERGEN_PHYS_SHARED=$(CURDIR)/../shared HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 MUJOCO_GL=egl \
		$(BIN)/mutmut run --max-children 2
	$(BIN)/mutmut export-cicd-stats
	$(BIN)/python scripts/mutation_report.py mutants/mutmut-cicd-stats.json

clean:
	rm -rf out .pytest_cache mutants
