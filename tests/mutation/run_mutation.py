"""Seeded, sampled mutation testing of the core modules (stdlib ``ast``; ``make mutation``).

Why not mutmut: mutmut 3 skips decorated functions (every numba ``@njit`` kernel,
i.e. most of the numerics here) and runs one test selection for the whole tree; the
kernels are what matter, each mutated module must be checked by its own tests only,
and the tests must run with ``NUMBA_DISABLE_JIT=1`` (a jitted mutant would recompile
every kernel). This runner does exactly that:

* mutation operators (``ast``): arithmetic swaps (``+ -``, ``* /``, ``** -> *``), comparison
  swaps (``< <=``, ``> >=``, ``== !=``, ``is``/``in`` negation), ``and <-> or``, removal of
  unary ``-`` and ``not``, numeric constant changes (``n -> n + 1`` for ints, which is the
  index shift in a subscript; ``x -> 2 x`` / ``0.0 -> 1.0`` for floats), ``True <-> False``.
  Strings, docstrings and the arguments of ``raise`` are never mutated;
* one file at a time, in a private copy of the tree (``--workdir``), the mutated
  file written with ``ast.unparse``; the mapped test files run with
  ``NUMBA_DISABLE_JIT=1 pytest -x -p no:randomly`` and a timeout;
* a seeded stratified random sample (per file, proportional, at least ``--min-per-file``),
  ``--max-mutants`` in all, stopped early after ``--budget-s`` (the report says so);
* results in ``--out`` (JSON lines, one per mutant) and a summary with the mutation
  score ``killed / (killed + survived)`` and its 95 % Wilson interval (timeouts count as
  killed and are reported separately).

Paths follow the layout after the vision refactor (``vision/closed_form/``, ``control/pose_filter.py``);
the first recorded run (results*.jsonl) sampled the same code at its pre-refactor paths.
"""

from __future__ import annotations

import argparse
import ast
import concurrent.futures as cf
import copy
import glob
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# mutated module(s) -> the tests that must kill their mutants
# Fast, sharp tests first: pytest -x stops at the first failure, so a killed mutant costs little.
V4 = "tests/test_survivors_v4_truth.py"  # the tests added for the gaps of the fourth sample (all modules)
KIN_TESTS = [V4, "tests/test_working_mode.py", "tests/test_kinematics_truth.py", "tests/test_kinematics_modes_truth.py",
             "tests/test_controller_truth.py", "tests/test_kinematics.py"]
VISION_TESTS = [V4, "tests/test_closed_form_kernels_truth.py", "tests/test_public_api.py",
                "tests/test_sources_truth.py::test_vision_source_paper_noise_is_the_one_pixel_model", "tests/test_vision.py"]
HAPTICS_TESTS = [V4, "tests/test_contacts_truth.py", "tests/test_haptics.py", "tests/test_reward.py"]
VISION_SOURCE_TEST = "tests/test_sources_truth.py::test_vision_source_paper_noise_is_the_one_pixel_model"
TARGETS: dict[str, list[str]] = {
    "mepam_env/kinematics/_kernels.py": KIN_TESTS,
    "mepam_env/kinematics/forward.py": KIN_TESTS,
    "mepam_env/kinematics/inverse.py": KIN_TESTS,
    "mepam_env/kinematics/velocity.py": KIN_TESTS,
    "mepam_env/kinematics/home.py": KIN_TESTS,
    "mepam_env/kinematics/workspace.py": KIN_TESTS,
    "mepam_env/vision/closed_form/line_estimator.py": VISION_TESTS,
    "mepam_env/vision/closed_form/_kernels.py": VISION_TESTS,
    "mepam_env/vision/_cylinder_kernels.py": VISION_TESTS,
    "mepam_env/control/controller.py": [V4, "tests/test_controller_truth.py", "tests/test_control.py"],
    "mepam_env/env/rewards.py": ["tests/test_reward.py"],
    "mepam_env/haptics/env_base.py": HAPTICS_TESTS,
    "mepam_env/haptics/contacts.py": HAPTICS_TESTS,
    "mepam_env/control/pose_filter.py": [V4, "tests/test_pose_filter_truth.py", "tests/test_filtering.py",
                                         "tests/test_kinematics_modes_truth.py::"
                                         "test_nearest_mode_selection_returns_each_mode_given_as_near"],
}
# too slow without the JIT (tens of seconds each); the rest of each file still runs
DESELECT = ["tests/test_kinematics.py::test_quartic_roots_agree_with_numerical_solver",
            "tests/test_kinematics.py::test_round_trip_on_1000_workspace_poses"]
PRELOAD = ("numpy", "scipy.linalg", "scipy.optimize", "scipy.spatial.transform", "numba", "mujoco", "gymnasium",
           "cv2", "yaml", "pytest", "_pytest.python", "xdist")
"""Imported once per worker before forking a child per mutant (saves their import time per mutant);
none of them imports mepam_env, so each child imports the mutated tree fresh."""

BINOP = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.Pow: ast.Mult,
         ast.FloorDiv: ast.Div, ast.Mod: ast.FloorDiv}
CMPOP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
         ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}


class _Mutator(ast.NodeTransformer):
    """Counts mutation sites in a fixed traversal order; applies site ``target`` (or none: -1)."""

    def __init__(self, target: int = -1) -> None:
        self.target = target
        self.sites: list[tuple[int, int, str]] = []  # (line, col, description)
        self.skip: set[int] = set()  # site indices never sampled (decorator arguments: @njit(cache=...))
        self._deco: set[int] = set()
        self.applied: str | None = None

    def visit_FunctionDef(self, node):
        for d in node.decorator_list:  # same traversal (site numbers unchanged); only flagged
            self._deco.update(id(x) for x in ast.walk(d))
        return self.generic_visit(node)

    def _site(self, node, desc) -> bool:
        k = len(self.sites)
        if id(node) in self._deco:
            self.skip.add(k)
        self.sites.append((getattr(node, "lineno", 0), getattr(node, "col_offset", 0), desc))
        if k == self.target:
            self.applied = desc
            return True
        return False

    # never mutate docstrings, error messages, f-strings
    def visit_Raise(self, node):
        return node

    def visit_JoinedStr(self, node):
        return node

    def visit_Expr(self, node):
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return node
        return self.generic_visit(node)

    def visit_Assign(self, node):
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return node
        return self.generic_visit(node)

    def visit_BinOp(self, node):
        self.generic_visit(node)
        new = BINOP.get(type(node.op))
        if new and self._site(node, f"{type(node.op).__name__} -> {new.__name__}"):
            node.op = new()
        return node

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        new = BINOP.get(type(node.op))
        if new and self._site(node, f"{type(node.op).__name__}= -> {new.__name__}="):
            node.op = new()
        return node

    def visit_Compare(self, node):
        self.generic_visit(node)
        for i, op in enumerate(node.ops):
            new = CMPOP.get(type(op))
            if new and self._site(node, f"{type(op).__name__} -> {new.__name__}"):
                node.ops[i] = new()
        return node

    def visit_BoolOp(self, node):
        self.generic_visit(node)
        new = ast.Or if isinstance(node.op, ast.And) else ast.And
        if self._site(node, f"{type(node.op).__name__} -> {new.__name__}"):
            node.op = new()
        return node

    def visit_UnaryOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, (ast.USub, ast.Not)) and self._site(node, f"remove unary {type(node.op).__name__}"):
            return node.operand
        return node

    def visit_Constant(self, node):
        v = node.value
        if isinstance(v, bool):
            if self._site(node, f"{v} -> {not v}"):
                return ast.copy_location(ast.Constant(not v), node)
        elif isinstance(v, int):
            if self._site(node, f"{v} -> {v + 1}"):
                return ast.copy_location(ast.Constant(v + 1), node)
        elif isinstance(v, float):
            new = 2.0 * v if v != 0.0 else 1.0
            if self._site(node, f"{v!r} -> {new!r}"):
                return ast.copy_location(ast.Constant(new), node)
        return node


def sites(path: Path) -> list[tuple[int, int, str]]:
    """Mutation sites of a file; decorator arguments (equivalent by construction: numba's ``cache``
    flag) are returned as None so that the numbering stays that of the traversal."""
    m = _Mutator()
    m.visit(ast.parse(path.read_text()))
    return [None if k in m.skip else s for k, s in enumerate(m.sites)]


def _Mutator_site(path: Path, k: int):
    m = _Mutator()
    m.visit(ast.parse(path.read_text()))
    return m.sites[k]


def mutant_source(path: Path, k: int) -> tuple[str, str]:
    m = _Mutator(k)
    tree = m.visit(ast.parse(path.read_text()))
    ast.fix_missing_locations(tree)
    return ast.unparse(tree), m.applied or "?"


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def sample(seed: int, max_mutants: int, min_per_file: int, only: list[str] | None, decorators: bool = False):
    """Stratified (per file, proportional) random sample of (file, site index, line, col, desc).

    ``decorators=True`` keeps decorator sites in the population (the sampling of the first recorded
    run, tests/mutation/results.jsonl, which predates their exclusion)."""
    rng = random.Random(seed)
    per = {f: sites(ROOT / f) for f in TARGETS if (ROOT / f).exists() and (not only or f in only)}
    if decorators:
        per = {f: [x if x is not None else _Mutator_site(ROOT / f, k) for k, x in enumerate(s)]
               for f, s in per.items()}
        valid = {f: list(range(len(s))) for f, s in per.items()}
        total = sum(len(v) for v in valid.values())
        out = []
        for f, s in per.items():
            n = min(len(s), max(min_per_file, round(max_mutants * len(s) / max(total, 1))))
            for k in sorted(rng.sample(range(len(s)), n)):
                out.append((f, k, *s[k]))
        rng.shuffle(out)
        return out, {f: len(v) for f, v in valid.items()}
    valid = {f: [k for k, x in enumerate(s) if x is not None] for f, s in per.items()}
    total = sum(len(v) for v in valid.values())
    out = []
    for f, ks in valid.items():
        n = min(len(ks), max(min_per_file, round(max_mutants * len(ks) / max(total, 1))))
        for k in sorted(rng.sample(ks, n)):
            out.append((f, k, *per[f][k]))
    rng.shuffle(out)  # interleave files so an early stop keeps the strata balanced
    return out, {f: len(v) for f, v in valid.items()}


def make_copy(dest: Path) -> None:
    for name in ("mepam_env", "agents", "tests", "configs"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml",):
        shutil.copy2(ROOT / name, dest / name)


def _env(workdir: Path) -> dict:
    return dict(NUMBA_DISABLE_JIT="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1",
                OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(workdir), PYTHONDONTWRITEBYTECODE="1")


def _pytest_args(workdir: Path, tests: list[str]) -> list[str]:
    tests = [t for t in tests if (workdir / t.split("::")[0]).exists()]
    return (["-x", "-q", "-p", "no:randomly", "-p", "no:cacheprovider", "-p", "no:xdist", "--no-header",
             "-o", "addopts="] + [a for d in DESELECT for a in ("--deselect", d)] + tests)


def run_tests(workdir: Path, tests: list[str], timeout_s: float) -> tuple[str, float]:
    """pytest in a fresh subprocess (baseline) -> (status, seconds)."""
    env = dict(os.environ, **_env(workdir))
    cmd = [sys.executable, "-m", "pytest"] + _pytest_args(workdir, tests)
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return "timeout", time.monotonic() - t0
    dt = time.monotonic() - t0
    return ("survived" if r.returncode == 0 else "killed" if r.returncode == 1 else f"error{r.returncode}"), dt


def run_tests_forked(workdir: Path, tests: list[str], timeout_s: float) -> tuple[str, float]:
    """pytest.main in a forked child of the preloaded worker -> (status, seconds)."""
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:  # child
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            os.environ.update(_env(workdir))
            os.chdir(workdir)
            sys.path.insert(0, str(workdir))
            import pytest

            rc = int(pytest.main(_pytest_args(workdir, tests)))
        except BaseException:  # noqa: BLE001
            rc = 99
        os._exit(rc)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() - t0 > timeout_s:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            return "timeout", time.monotonic() - t0
        time.sleep(0.2)
    dt = time.monotonic() - t0
    rc = os.waitstatus_to_exitcode(status)
    return ("survived" if rc == 0 else "killed" if rc == 1 else f"error{rc}"), dt


def worker(args):
    wid, jobs, budget_end, timeout_s, out_path = args
    base = Path(tempfile.mkdtemp(prefix=f"mut{wid}_"))
    os.environ.update(NUMBA_DISABLE_JIT="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                      MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    import importlib

    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    try:
        make_copy(base)
        results = []
        for f, k, line, col, desc in jobs:
            if time.monotonic() > budget_end:
                break
            target = base / f
            original = (ROOT / f).read_text()
            src, applied = mutant_source(ROOT / f, k)
            target.write_text(src)
            try:
                status, dt = run_tests_forked(base, TARGETS[f], timeout_s)
            finally:
                target.write_text(original)
            rec = dict(file=f, site=k, line=line, col=col, mutation=applied, status=status, seconds=round(dt, 2))
            results.append(rec)
            with open(out_path, "a") as fh:
                fh.write(json.dumps(rec) + "\n")
        return results
    finally:
        shutil.rmtree(base, ignore_errors=True)


def baseline(timeout_s: float) -> None:
    """Every mapped test selection passes on the unmutated (re-unparsed) tree."""
    base = Path(tempfile.mkdtemp(prefix="mutbase_"))
    try:
        make_copy(base)
        for f in TARGETS:
            (base / f).write_text(ast.unparse(ast.parse((ROOT / f).read_text())))
        for tests in sorted({tuple(t) for t in TARGETS.values()}):
            status, dt = run_tests(base, list(tests), timeout_s)
            print(f"baseline {' '.join(tests)}: {status} ({dt:.0f} s)", flush=True)
            if status != "survived":
                raise SystemExit(f"baseline failed for {tests}: fix the tests first")
    finally:
        shutil.rmtree(base, ignore_errors=True)


def summarize(records, counts, elapsed_s, planned) -> str:
    by = {}
    for r in records:
        by.setdefault(r["file"], []).append(r)
    lines = [f"mutants run: {len(records)} of {planned} sampled (of {sum(counts.values())} sites), "
             f"wall time {elapsed_s / 60:.1f} min"]
    tot_k = tot_n = 0
    for f in sorted(by):
        rs = by[f]
        k = sum(r["status"] in ("killed", "timeout") or r["status"].startswith("error") for r in rs)
        n = sum(r["status"] != "skipped" for r in rs)
        tot_k, tot_n = tot_k + k, tot_n + n
        lines.append(f"  {f}: {k}/{n} killed ({100 * k / max(n, 1):.0f} %), {counts.get(f, 0)} sites")
    lo, hi = wilson(tot_k, tot_n)
    timeouts = sum(r["status"] == "timeout" for r in records)
    errors = sum(r["status"].startswith("error") for r in records)
    lines.append(f"score {tot_k}/{tot_n} = {100 * tot_k / max(tot_n, 1):.1f} % "
                 f"(95 % Wilson CI {100 * lo:.1f}-{100 * hi:.1f} %); timeouts {timeouts}, collection errors {errors}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20261216)
    ap.add_argument("--max-mutants", type=int, default=320)
    ap.add_argument("--min-per-file", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--budget-s", type=float, default=40 * 60, help="stop starting mutants after this")
    ap.add_argument("--timeout-s", type=float, default=240.0, help="per mutant (a hang counts as killed)")
    ap.add_argument("--only", nargs="*", help="restrict to these files")
    ap.add_argument("--out", default="mutation_results.jsonl")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--list", action="store_true", help="print the site counts and exit")
    ap.add_argument("--rerun", help="re-run the survivors of this results file against the current tests")
    ap.add_argument("--skip-done", nargs="*", default=[], help="results files whose mutants are not run again")
    ap.add_argument("--summarize", nargs="*", help="only print the summary of these results files (the last "
                                                  "record of a mutant wins, so a rerun overrides)")
    ap.add_argument("--reverse", action="store_true", help="run the sampled mutants from the end")
    ap.add_argument("--decorators", action="store_true",
                    help="sample decorator sites too (reproduces the sample of the first recorded run)")
    args = ap.parse_args(argv)
    jobs, counts = sample(args.seed, args.max_mutants, args.min_per_file, args.only, args.decorators)
    if args.summarize:
        recs = {}
        for fn in args.summarize:
            for x in Path(fn).read_text().splitlines():
                if x.strip():
                    r = json.loads(x)
                    recs[(r["file"], r["site"])] = r
        print(summarize(list(recs.values()), counts, 0.0, len(jobs)))
        return 0
    done = set()
    for fn in args.skip_done:
        for x in Path(fn).read_text().splitlines():
            if x.strip():
                r = json.loads(x)
                done.add((r["file"], r["site"]))
    jobs = [j for j in jobs if (j[0], j[1]) not in done]
    if args.reverse:  # e.g. a continuation while another run still works through the front of the list
        jobs = jobs[::-1]
    if args.rerun:
        prev = [json.loads(x) for x in Path(args.rerun).read_text().splitlines() if x.strip()]
        jobs = [(r["file"], r["site"], r["line"], r["col"], r["mutation"]) for r in prev if r["status"] == "survived"]
    if args.list:
        print(json.dumps(counts, indent=1), len(jobs))
        return 0
    t0 = time.monotonic()
    if not args.no_baseline:
        baseline(args.timeout_s)
    Path(args.out).write_text("")
    end = t0 + args.budget_s
    chunks = [(w, jobs[w::args.workers], end, args.timeout_s, args.out) for w in range(args.workers)]
    records = []
    with cf.ProcessPoolExecutor(args.workers) as ex:
        for res in ex.map(worker, chunks):
            records += res
    elapsed = time.monotonic() - t0
    text = summarize(records, counts, elapsed, len(jobs))
    print(text)
    Path(args.out).with_suffix(".summary.txt").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
