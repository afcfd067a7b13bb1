"""Generic helpers shared by the benchmark modes: tables, files, machine info, timing.

Nothing here knows about the MEPaM; every mode (``pose``, ``vision``, ``env``, ...)
may reuse it.
"""

from __future__ import annotations

import csv
import math
import os
import platform
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover - tqdm is a dependency
    tqdm = None

# ---- formatting ----------------------------------------------------------------


def fmt_sci(x: float | None, digits: int = 2, missing: str = "n/a") -> str:
    """``1.23e-04`` style; ``missing`` for None or non-finite values (never "nan" in a table)."""
    if x is None or not math.isfinite(x):
        return missing
    return f"{x:.{digits}e}"


def markdown_table(headers: Sequence[str], rows: Iterable[Sequence[Any]], align: str | None = None) -> str:
    """A GitHub-flavoured Markdown table; cells are ``str()``-ed.

    Args:
        align: one character per column, ``l``, ``r`` or ``c`` (default: first column
            left, the others right).
    """
    rows = [[str(c) for c in r] for r in rows]
    n = len(headers)
    if any(len(r) != n for r in rows):
        raise ValueError(f"every row must have {n} cells")
    align = align or ("l" + "r" * (n - 1))
    if len(align) != n or set(align) - set("lrc"):
        raise ValueError(f"align must be {n} characters from 'lrc', got {align!r}")
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    widths = [max(w, 3) for w in widths]

    def cell(text: str, i: int) -> str:
        return {"l": text.ljust, "r": text.rjust, "c": text.center}[align[i]](widths[i])

    rule = {"l": lambda w: ":" + "-" * (w - 1), "r": lambda w: "-" * (w - 1) + ":",
            "c": lambda w: ":" + "-" * (w - 2) + ":"}
    lines = ["| " + " | ".join(cell(h, i) for i, h in enumerate(headers)) + " |",
             "| " + " | ".join(rule[align[i]](widths[i]) for i in range(n)) + " |"]
    lines += ["| " + " | ".join(cell(c, i) for i, c in enumerate(r)) + " |" for r in rows]
    return "\n".join(lines)


# ---- files ---------------------------------------------------------------------


def ensure_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` (and parents) if needed; returns it as a Path."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def write_csv(path: str | os.PathLike, headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
    """Write a CSV file with a header row (floats are written with full precision)."""
    p = Path(path)
    with p.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(headers)
        w.writerows([repr(c) if isinstance(c, float) else c for c in r] for r in rows)
    return p


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (newline-terminated) to ``path``."""
    p = Path(path)
    p.write_text(text if text.endswith("\n") else text + "\n")
    return p


# ---- machine -------------------------------------------------------------------


def cpu_info() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo`` "model name", else ``platform.processor()``) and core counts.

    ``logical_cores`` is ``os.cpu_count()``; ``usable_cores`` the CPUs this process
    may run on (``sched_getaffinity``, e.g. limited by a container).
    """
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    model = model or platform.processor() or platform.machine() or "unknown"
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 1
    return {"model": model, "logical_cores": os.cpu_count() or 1, "usable_cores": usable,
            "python": platform.python_version(), "platform": platform.platform()}


def cpu_summary() -> str:
    """One line: ``CPU: <model>, <n> cores (<m> usable)``."""
    c = cpu_info()
    return f"CPU: {c['model']}, {c['logical_cores']} logical cores ({c['usable_cores']} usable)"


# ---- timing --------------------------------------------------------------------


def median_call_time_us(
    fn: Callable[..., Any],
    *args: Any,
    n_batches: int = 30,
    min_batch_s: float = 0.01,
    warmup_calls: int = 20,
    **kwargs: Any,
) -> float:
    """Median over batches of the mean time of one ``fn(*args, **kwargs)`` call, in µs.

    The function is first called ``warmup_calls`` times (JIT compilation, caches),
    then the number of calls per batch is doubled until one batch lasts at least
    ``min_batch_s``; then ``n_batches`` such batches are timed with
    ``time.perf_counter``. The median of the per-batch means resists the odd slow
    batch (scheduler, GC). ``fn``'s own keyword arguments must not be named like
    the control arguments; wrap it in a lambda otherwise.
    """
    if n_batches < 1 or warmup_calls < 0 or not min_batch_s > 0.0:
        raise ValueError("need n_batches >= 1, warmup_calls >= 0 and min_batch_s > 0")
    for _ in range(warmup_calls):
        fn(*args, **kwargs)
    per_batch = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn(*args, **kwargs)
        if time.perf_counter() - t0 >= min_batch_s or per_batch >= 1 << 24:
            break
        per_batch *= 2
    means = []
    for _ in range(n_batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn(*args, **kwargs)
        means.append((time.perf_counter() - t0) / per_batch)
    return statistics.median(means) * 1e6


def best_rate_per_s(fn: Callable[[], Any], n_items: int, repeats: int = 3) -> float:
    """Items per second of ``fn()`` processing ``n_items``, best of ``repeats`` runs.

    Warm up (e.g. call ``fn`` on a small input) before, if it compiles on first call.
    """
    if n_items < 1 or repeats < 1:
        raise ValueError("need n_items >= 1 and repeats >= 1")
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n_items / best if best > 0.0 else math.inf


class Stopwatch:
    """Wall-clock timer: ``with Stopwatch() as sw: ...; sw.elapsed_s`` (also usable unstarted)."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.t1: float | None = None

    def __enter__(self) -> "Stopwatch":
        self.t0 = time.perf_counter()
        self.t1 = None
        return self

    def __exit__(self, *exc: object) -> None:
        self.t1 = time.perf_counter()

    @property
    def elapsed_s(self) -> float:
        return (self.t1 if self.t1 is not None else time.perf_counter()) - self.t0


def progress(iterable: Iterable, desc: str, total: int | None = None, **kwargs: Any):
    """A tqdm progress bar on stderr (cleared when done); plain iterable if tqdm is missing."""
    if tqdm is None:  # pragma: no cover - tqdm is a dependency
        return iterable
    return tqdm(iterable, desc=desc, total=total, leave=False, dynamic_ncols=True, **kwargs)
