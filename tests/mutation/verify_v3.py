"""Apply given mutants one at a time (a private copy of the tree, NUMBA_DISABLE_JIT=1) and run the
named tests against each: the by-hand kill check of tests/mutation_survivors_v3.md.

    python tests/mutation/verify_v3.py --out OUT.jsonl --tests T1 [T2 ...] --mutants FILE:SITE [FILE:SITE ...]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import run_mutation as m  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--tests", nargs="+", required=True)
    ap.add_argument("--mutants", nargs="+", required=True, help="file:site")
    args = ap.parse_args(argv)
    import os
    os.environ.update(NUMBA_DISABLE_JIT="1")
    for n in m.PRELOAD:
        try:
            __import__(n)
        except ImportError:
            pass
    base = Path(tempfile.mkdtemp(prefix="mutverify_"))
    try:
        m.make_copy(base)
        with open(args.out, "a") as out:
            for spec in args.mutants:
                f, k = spec.rsplit(":", 1)
                orig = (m.ROOT / f).read_text()
                src, desc = m.mutant_source(m.ROOT / f, int(k))
                (base / f).write_text(src)
                try:
                    st, dt = m.run_tests_forked(base, args.tests, 600)
                finally:
                    (base / f).write_text(orig)
                rec = dict(file=f, site=int(k), mutation=desc, status=st, seconds=round(dt, 1), tests=args.tests)
                print(json.dumps(rec), flush=True)
                out.write(json.dumps(rec) + "\n")
                out.flush()
    finally:
        shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
