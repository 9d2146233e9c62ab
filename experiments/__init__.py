"""Experiments behind numbers the docs quote: measurements of the controllers and of a sweep's result.

Not part of the installed library; run them from the repository root (each also runs as a script,
``python experiments/<name>.py``):

    python -m experiments.fat_targets          issue #10's FAT targets over 92 cases (docs/controllers.md)
    python -m experiments.fat_nominal          a FAT variant (e.g. with ki) on the nominal runs (docs/controllers.md)
    python -m experiments.contour_generality   X-Y contours not in the repository (README, docs/controllers.md)
    python -m experiments.loop_damping         the damping of the sampled position loop's mode (docs/controllers.md)
    python -m experiments.stuck_step_plants    eq (8)'s stick_gain over the committed plant spread (docs/controllers.md)
    python -m experiments.sweep_reading        the counts read from a sweep's samples.csv (docs/sweep.md, README)
    python -m experiments.honest_comparisons   issue #22's held-out comparison of fat, fat-frozen and the fair PID
                                               (a package; docs/controllers.md, docs/results.md, docs/changelog.md)

Each module states what it measures and where it is quoted; each has ``main(argv) -> int`` and ``--help``.
"""
