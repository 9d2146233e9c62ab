"""The scorecard: a committed suite of cases run for every controller, move 1 (the model's) apart from the first
move back (the transfer) and the repeats (pztsim/move_classes.py), and the honest comparisons (the adaptive law
against the same law frozen, and against the tuned and the fair baselines).

A suite is a TOML file (``scenarios/suites/default.toml``)::

    name = "default"
    description = "..."
    controllers = ["pid-tuned", "pid-karnopp", "fat", "fat-frozen"]   # the labels scored, in this order
    adaptive = "fat"                 # the adaptive law ...
    ablation = "fat-frozen"          # ... the same law with its adaptation off ...
    baseline = "pid-tuned"           # ... the baseline (a PID tuned by `pztsim tune` on nominal cases) ...
    compare = ["pid-karnopp"]        # ... and more controllers the targets and families compare it with

    [[case]]
    name = "x_cubic_5mms+10%"
    scenario = "../x_cubic_5mms.toml"    # relative to the suite file, or a bundled name: "x_cubic_5mms"
    kind = "mismatch"                # nominal | mismatch | repeat | contour (what the targets look at)
    friction = 1.10                  # optional: the plant's Coulomb and static friction x this, both directions
    scale.plant = { Fc_pos = 1.1, Fs_pos = 1.1 }   # optional: factors on the scenario's own plant values,
                                     # per parameter (two axes: scale.axes.<axis>.plant.<param>)
    family = "one direction"         # optional: the kind of friction change (the family table groups by it)
    goal = 0.5                       # repeat cases: mean of the last 3 moves <= goal x move 1
    [case.plant]                     # optional overrides, as Scenario.with_overrides takes them
    [case.trajectory]

Every case runs each scored label its scenario has, and every controller the caller adds
(``controllers={label: (fmu_path, {parameter: value})}``: ``pztsim score --controller mine=Mine.fmu``).

Targets (issue #28's, and #22's on repeated moves, contours and rest; written once in targets.py), on the cases
of their kind:
    mismatch   the transfer: adaptive <= 1.1 x ablation in >= 90 % of the cases and <= 1.3 x in every case;
               the repeats (their mean max |e|): adaptive <= 0.5 x ablation in >= 90 %, median ratio <= 0.35;
               <= 0.75 x each ``compare`` controller in >= 90 % and <= 0.75 x the baseline in >= 80 %
    repeat     mean max |e| of the last 3 moves <= goal x move 1 (the adaptive law)
    nominal    adaptive <= ablation + 0.3 um and <= 1.1 x baseline (max |e|); every case: the adaptive law's
               rest error <= 0.3 um (on the true position where the plant's encoder is noisy)
    contour    adaptive <= 1.1 x ablation (max contour error), every case
The family table (``families.family_table``): per ``family`` the median ratios of the transfer and the repeats.
Results: ``Scorecard.rows`` ({case: {label: metrics or an error text}}), ``.targets``, ``.table()``,
``.markdown()``, ``.write(out)`` (scorecard.json, scorecard.md, scorecard.png; atomically).
"""

from .families import family_table
from .run import Scorecard, score
from .suite import DEFAULT_SUITE, KINDS, SUITES, Case, Suite, case_scenarios, load_suite
from .tables import compact_markdown, format_table, markdown_table
from .targets import NOMINAL_SLACK_UM, REST_UM, Target, targets

__all__ = ["Case", "DEFAULT_SUITE", "family_table", "KINDS", "NOMINAL_SLACK_UM", "REST_UM", "SUITES", "Scorecard", "Suite", "Target",
           "case_scenarios", "compact_markdown", "format_table", "load_suite", "markdown_table", "score", "targets"]
