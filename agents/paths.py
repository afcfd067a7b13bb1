"""Where the command-line tools read configs and write outputs.

=====================  ==========================================================
what                   default (relative paths are under the current directory)
=====================  ==========================================================
training runs          ``$MEPAM_RUNS_DIR`` if set, else ``./runs``
                       (``agents.train --runs-root``; ``--out`` names the run dir)
benchmark outputs      ``$MEPAM_RESULTS_DIR/<mode>`` if set, else ``./results/<mode>``
                       (``agents.benchmark MODE --out``)
shipped configs        ``agents/configs/*.yaml`` inside the installed package;
                       ``--config NAME`` finds ``NAME.yaml`` there (a path works too)
=====================  ==========================================================
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

RUNS_DIR_ENV = "MEPAM_RUNS_DIR"
RESULTS_DIR_ENV = "MEPAM_RESULTS_DIR"
CONFIG_DIR = Path(__file__).resolve().parent / "configs"
"""The shipped YAML configs (package data)."""


def runs_root() -> Path:
    """Parent of default run directories: ``$MEPAM_RUNS_DIR``, else ``runs`` (current directory)."""
    return Path(os.environ.get(RUNS_DIR_ENV) or "runs")


def results_dir(mode: str) -> Path:
    """Default output directory of benchmark ``mode``: ``$MEPAM_RESULTS_DIR/<mode>``, else ``results/<mode>``."""
    return Path(os.environ.get(RESULTS_DIR_ENV) or "results") / mode


def results_help(mode: str) -> str:
    """``--out`` help (argparse expands ``%(default)s``)."""
    return (f"output directory (default: %(default)s: ${RESULTS_DIR_ENV}/{mode} if that variable is set, "
            f"else results/{mode} under the current directory)")


def shipped_configs() -> list[str]:
    """Names of the shipped configs (``agents.train --config NAME``)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def resolve_config(name_or_path: str | Path) -> Path:
    """A config file: ``name_or_path`` if it exists, else the shipped ``<name>.yaml`` (with or without
    the suffix, also ``configs/<name>.yaml`` as the README writes it). FileNotFoundError listing the
    shipped names otherwise."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    cand = CONFIG_DIR / p.name
    for c in (cand, cand.with_name(cand.name + ".yaml")):
        if c.is_file() and (len(p.parts) == 1 or p.parent.name == "configs"):
            return c
    raise FileNotFoundError(f"no config {str(name_or_path)!r}: not a file, and not a shipped config "
                            f"(shipped: {', '.join(shipped_configs())})")


def prog(script: str, module: str) -> str:
    """argparse ``prog``: the console script's name when started as ``script``, else ``python -m module``."""
    return script if Path(sys.argv[0]).name == script else f"python -m {module}"
