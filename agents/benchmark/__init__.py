"""Benchmarks of the MEPaM package: ``python -m agents.benchmark MODE [options]``.

Each mode is a module of this package with ``add_arguments(parser)`` and
``run(args) -> int``, registered in :data:`agents.benchmark.__main__.MODES`.

Layout (imports only go down this list, never back up):

* modes: :mod:`.pose`, :mod:`.estimator` (+ :mod:`.estimator_filter`, its filter study),
  :mod:`.env_speed`, :mod:`.wall`, :mod:`.controllers`, :mod:`.vision`;
* their figures (matplotlib): :mod:`.pose_plots`, :mod:`.estimator_plots`, :mod:`.wall_plots`,
  :mod:`.controllers_plots`;
* shared by several modes: :mod:`.trajectory` (the paper's section IV actuator trajectory),
  :mod:`.traces` (haptic-loop recording, energy balance, step response), :mod:`.optional`
  (optional parts of ``mepam_env``) and :mod:`.report` (tables, CSV, CPU info, timing; knows
  nothing about the MEPaM).
"""
