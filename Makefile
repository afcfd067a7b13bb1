# mepam-haptic: `make run` runs the main job, `make test` runs the test suite.
# Both create/refresh the virtualenv .venv first (`make venv`); `make test` also runs the Ray smoke
# tests (tests/test_ray_*.py) in their own virtualenv .venv-ray (`make venv-ray`: requirements-ray.lock, which
# pins gymnasium 1.2.2 as ray[rllib]==2.60.0 requires; the main lock keeps gymnasium 1.4.0; docs/ray.md).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

# pytest-xdist workers (0 = no xdist). Two workers on the 2-core machine, each
# with single-threaded BLAS/OpenMP: with the default 2 BLAS threads per worker,
# a numpy-heavy suite ran 3.5x slower under -n 2 than serially (oversubscription);
# capped at 1 thread it ran 1.6x faster. Override: make test PYTEST_WORKERS=0
PYTEST_WORKERS ?= 2
PYTEST_ARGS    ?=

ifeq ($(filter 0 1,$(PYTEST_WORKERS)),)
THREAD_CAPS := OMP_NUM_THREADS=$${OMP_NUM_THREADS:-1} OPENBLAS_NUM_THREADS=$${OPENBLAS_NUM_THREADS:-1}
endif

.PHONY: venv venv-ray run test test-main test-ray test-shuffled mutation clean

venv: $(STAMP)

$(PY):
	$(PYTHON) -m venv $(VENV)

# Reinstalls only when pyproject.toml or the lock changed (or the stamp is gone).
$(STAMP): pyproject.toml requirements.lock | $(PY)
	$(PY) -m pip install -r requirements.lock
	$(PY) -m pip install --no-deps --no-build-isolation -e .
	touch $@

VENV_RAY  := .venv-ray
RAY_TESTS := tests/test_ray_rllib.py tests/test_ray_sweep.py
PY_RAY    := $(VENV_RAY)/bin/python
STAMP_RAY := $(VENV_RAY)/.installed

venv-ray: $(STAMP_RAY)

$(PY_RAY):
	$(PYTHON) -m venv $(VENV_RAY)

$(STAMP_RAY): pyproject.toml requirements-ray.lock | $(PY_RAY)
	$(PY_RAY) -m pip install -r requirements-ray.lock
	$(PY_RAY) -m pip install --no-deps --no-build-isolation -e .
	touch $@

# The main job: the paper reproduction (quick) and the controller benchmark (quick), a minute or two.
run: venv
	MUJOCO_GL=egl $(PY) -m agents.benchmark pose --quick
	MUJOCO_GL=egl $(PY) -m agents.benchmark controllers --quick

# In file order by default (-p no:randomly), so a CI run is reproducible; `make test-shuffled SEED=N`
# runs the same suite in pytest-randomly's order N (the suite passes in any order: each test seeds
# its own generators).
SEED ?= 1
test: test-main test-ray

test-main: venv
	MUJOCO_GL=egl $(THREAD_CAPS) $(PY) -m pytest -q -n $(PYTEST_WORKERS) -p no:randomly --ignore=tests/test_ray_rllib.py --ignore=tests/test_ray_sweep.py $(PYTEST_ARGS)

# The Ray smoke tests, serially (each test starts and shuts down its own local Ray instance on the
# machine's 2 CPUs); the workers' BLAS/OpenMP threads are capped by agents.rllib.train.WORKER_ENV.
test-ray: venv-ray
	MUJOCO_GL=egl OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(PY_RAY) -m pytest -q -p no:randomly $(RAY_TESTS) $(PYTEST_ARGS)

test-shuffled: venv
	MUJOCO_GL=egl $(THREAD_CAPS) $(PY) -m pytest -q -n $(PYTEST_WORKERS) -p randomly --randomly-seed=$(SEED) --ignore=tests/test_ray_rllib.py --ignore=tests/test_ray_sweep.py $(PYTEST_ARGS)

# Mutation testing of the core modules (not part of `make test` or CI): a seeded, stratified sample of
# ast mutants, each run against its module's tests with NUMBA_DISABLE_JIT=1 (tests/mutation/run_mutation.py;
# results in tests/mutation/results.jsonl and .summary.txt). CPU-heavy: niced, bounded by --budget-s.
MUTATION_ARGS ?= --workers 2 --max-mutants 320 --budget-s 2400
mutation: venv
	nice -n 10 env MUJOCO_GL=egl $(PY) tests/mutation/run_mutation.py $(MUTATION_ARGS) --out tests/mutation/results.jsonl

clean:
	rm -rf $(VENV) $(VENV_RAY) build *.egg-info .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
