"""Command-line error handling of ``agents.train``, ``agents.evaluate`` and ``agents.benchmark``.

Every user error is one line on stderr and exit code 2, before any work: :func:`user_errors`
turns the known error types into that line; :func:`check_hyperparams` checks the main PPO/SAC
hyperparameters' ranges; :func:`check_env_kwargs` builds the env once and closes it;
:func:`staged_dir` writes a run into a temporary sibling directory and renames it at the end
(nothing half-written is left behind on failure).
"""

from __future__ import annotations

import contextlib
import math
import shutil
import signal
import sys
import tempfile
from pathlib import Path

import yaml

EXIT_USAGE = 2

# name: (predicate, range text) for the main SB3 PPO / SAC / TD3 / A2C hyperparameters
_RANGES = {
    "gamma": (lambda v: 0.0 < v <= 1.0, "in (0, 1]"),
    "gae_lambda": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
    "tau": (lambda v: 0.0 < v <= 1.0, "in (0, 1]"),
    "learning_rate": (lambda v: v > 0.0, "> 0"),
    "ent_coef": (lambda v: v >= 0.0, ">= 0"),
    "vf_coef": (lambda v: v >= 0.0, ">= 0"),
    "clip_range": (lambda v: v > 0.0, "> 0"),
    "max_grad_norm": (lambda v: v > 0.0, "> 0"),
    "n_steps": (lambda v: v >= 1, ">= 1 (integer)"),
    "batch_size": (lambda v: v >= 1, ">= 1 (integer)"),
    "n_epochs": (lambda v: v >= 1, ">= 1 (integer)"),
    "buffer_size": (lambda v: v >= 1, ">= 1 (integer)"),
    "learning_starts": (lambda v: v >= 0, ">= 0 (integer)"),
    "train_freq": (lambda v: v >= 1, ">= 1 (integer)"),
    "gradient_steps": (lambda v: v >= 1 or v == -1, ">= 1 or -1 (integer)"),
}
_INTEGERS = {"n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts", "train_freq", "gradient_steps"}


def check_hyperparams(hp) -> None:
    """ValueError naming ``hyperparams.<key>`` and its valid range for an out-of-range value
    (schedules ``"lin_<x>"`` are checked on x; other keys are left to the algorithm)."""
    for key, value in dict(hp or {}).items():
        if key not in _RANGES:
            continue
        ok, text = _RANGES[key]
        v = value
        if key == "ent_coef" and isinstance(v, str) and v.startswith("auto"):  # SAC: "auto" or "auto_<init>"
            if v == "auto":
                continue
            v = v[5:]
            try:
                v = float(v)
            except ValueError:
                raise ValueError(f"hyperparams.ent_coef must be 'auto', 'auto_<x>' or a number >= 0, "
                                 f"got {value!r}") from None
        if isinstance(v, str) and v.startswith("lin_"):
            try:
                v = float(v[4:])
            except ValueError:
                continue
        if key == "train_freq" and isinstance(v, (list, tuple)) and v:
            v = v[0]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"hyperparams.{key} must be a number {text}, got {value!r}")
        if key in _INTEGERS and not float(v).is_integer():
            raise ValueError(f"hyperparams.{key} must be an integer {text}, got {value!r}")
        if not (math.isfinite(v) and ok(v)):
            raise ValueError(f"hyperparams.{key} must be {text}, got {value!r}")


def check_env_kwargs(env_kwargs: dict, env_id: str | None = None) -> None:
    """Build the env once with ``env_kwargs`` (``env_id`` default: the newest version) and close it (the
    env's own checks name the argument)."""
    import gymnasium as gym

    import mepam_env  # registers the env

    env_id = env_id or mepam_env.ENV_ID

    from .runs import make_env

    env = make_env(env_id, **dict(env_kwargs or {}))
    env.close()


def one_line(exc: BaseException) -> str:
    """``error: <message>`` on one line (YAML errors: their first line with the place)."""
    if isinstance(exc, yaml.YAMLError):
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        text = f"YAML syntax error{where}: {getattr(exc, 'problem', None) or exc}"
    else:
        text = str(exc) or type(exc).__name__
    return "error: " + " ".join(text.split())


def fail(exc_or_text) -> int:
    """Print the one-line error on stderr; returns :data:`EXIT_USAGE`."""
    msg = exc_or_text if isinstance(exc_or_text, str) else one_line(exc_or_text)
    print(msg if msg.startswith("error: ") else "error: " + msg, file=sys.stderr)
    return EXIT_USAGE


USER_ERRORS = (ValueError, TypeError, KeyError, FileNotFoundError, FileExistsError, yaml.YAMLError)
"""Error types that are the user's (bad config, bad argument, missing file)."""


def existing_run_dir(run_dir: Path | str | None, overwrite: bool) -> str | None:
    """The one-line refusal for an existing non-empty ``run_dir`` (None: go ahead; also for no ``run_dir``)."""
    if run_dir is None:
        return None
    run_dir = Path(run_dir)
    if run_dir.exists() and (not run_dir.is_dir() or any(run_dir.iterdir())) and not overwrite:
        return (f"error: run directory {run_dir} exists; pass --overwrite to replace it "
                "or --out for another directory")
    return None


@contextlib.contextmanager
def staged_dir(final: Path, overwrite: bool = False):
    """Yield a temporary sibling directory of ``final``; on success it replaces ``final`` (renamed;
    an existing ``final`` only with ``overwrite``), on any exception it is removed."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():
        if not overwrite and (not final.is_dir() or any(final.iterdir())):
            shutil.rmtree(tmp, ignore_errors=True)
            raise FileExistsError(f"run directory {final} exists")
        shutil.rmtree(final) if final.is_dir() else final.unlink()
    tmp.rename(final)


def interrupt_on_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the learner (so the model is saved), also when the
    shell started us in the background with SIGINT ignored. SubprocVecEnv workers and Ray's env runners
    ignore SIGINT, so a terminal Ctrl-C (sent to the whole process group) does not kill them before the save."""

    def handler(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
