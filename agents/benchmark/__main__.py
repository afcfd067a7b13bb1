"""Command line: ``python -m agents.benchmark MODE [options]``.

To add a mode, write a module ``agents/benchmark/<mode>.py`` with
``add_arguments(parser: argparse.ArgumentParser) -> None`` and
``run(args: argparse.Namespace) -> int`` (exit code), and add one entry to
:data:`MODES`. Only the selected mode's module is imported, so a mode with heavy
dependencies (MuJoCo, torch) costs nothing to the others.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..paths import prog

MODES: dict[str, tuple[str, str]] = {
    # name: (module, one-line help)
    "pose": ("agents.benchmark.pose", "paper section IV reproduction (Figs 10-15) and pose-estimator speed"),
    "estimator": ("agents.benchmark.estimator",
                  "refined (ML) estimator vs closed form vs CRLB, observability maps, pose filter"),
    "env": ("agents.benchmark.env_speed", "steps/s vs Reacher-v5, real-time factors, random-action robustness sweep"),
    "wall": ("agents.benchmark.wall", "wall rendering: static force accuracy per pose source, 5 kN/m step response"),
    "controllers": ("agents.benchmark.controllers",
                    "pose source x controller x held-out profile/task grid: transparency, passivity, speed"),
    "vision": ("agents.benchmark.vision",
               "edge lines extracted from rendered camera images vs the paper's 1-px noise: accuracy, speed"),
    "integrity": ("agents.benchmark.integrity",
                  "corrupted lines and images: estimates returned ok=True with a large error, false alarms"),
    "zwidth": ("agents.benchmark.zwidth",
               "Z-width at the user port: largest passive wall K vs B per pose source, controller, hand"),
    "passivity": ("agents.benchmark.passivity_targets",
                  "issue #10 targets: passivity controller and latency-aware sources, energy at the user port"),
    "calibration": ("agents.benchmark.calibration",
                    "calibrate true devices from their leg camera: encoder + FK before / after"),
    "device-errors": ("agents.benchmark.device_errors",
                      "encoder + FK vs vision on non-nominal devices: each error class, typical, worn"),
}
"""Registered modes: name -> (module path, help text)."""


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The parser; the options of the mode named in ``argv`` (if any) are added by its module."""
    parser = argparse.ArgumentParser(prog=prog("mepam-benchmark", "agents.benchmark"),
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="mode", metavar="MODE", required=True)
    selected = next((a for a in argv if a in MODES), None)
    for name, (module, help_text) in MODES.items():
        sp = sub.add_parser(name, help=help_text, description=help_text,
                            formatter_class=argparse.ArgumentDefaultsHelpFormatter)
        if name == selected:
            importlib.import_module(module).add_arguments(sp)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    return int(importlib.import_module(MODES[args.mode][0]).run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
