"""The scorecard: a committed suite of cases run for every controller, move 1 apart from moves 2+, and the
honest comparisons (the adaptive law against the same law frozen, and against the fair baseline).

A suite is a TOML file (``scenarios/suites/default.toml``)::

    name = "default"
    description = "..."
    controllers = ["pid-karnopp", "fat", "fat-frozen"]   # the labels scored, in this order
    adaptive = "fat"                 # the adaptive law ...
    ablation = "fat-frozen"          # ... the same law with its adaptation off ...
    baseline = "pid-karnopp"         # ... and the fair baseline with every non-adaptive part

    [[case]]
    name = "x_cubic_5mms+10%"
    scenario = "../x_cubic_5mms.toml"    # relative to the suite file
    kind = "mismatch"                # nominal | mismatch | repeat | contour (what the targets look at)
    friction = 1.10                  # optional: the plant's Coulomb and static friction x this, both directions
    goal = 0.5                       # repeat cases: mean of the last 3 moves <= goal x move 1
    [case.plant]                     # optional overrides, as Scenario.with_overrides takes them
    [case.trajectory]

Every case runs each scored label its scenario has, and every controller the caller adds
(``controllers={label: (fmu_path, {parameter: value})}``: ``pztsim score --controller mine=Mine.fmu``).

Targets (issue #22's, written once in targets.py; checked on the cases of their kind):
    mismatch   moves 2+: adaptive <= 0.8 x ablation in >= 85 % of the cases; <= 0.75 x baseline in >= 80 %;
               whole run: adaptive <= 1.1 x ablation in every case
    repeat     mean max |e| of the last 3 moves <= goal x move 1 (the adaptive law)
    nominal    adaptive <= ablation + 0.5 um (max |e|); every case: the adaptive law's rest error <= 0.3 um
               (on the true position where the plant's encoder is noisy)
Results: ``Scorecard.rows`` ({case: {label: metrics or an error text}}), ``.targets``, ``.table()``,
``.markdown()``, ``.write(out)`` (scorecard.json, scorecard.md, scorecard.png; atomically).
"""

from .run import Scorecard, score
from .suite import DEFAULT_SUITE, KINDS, SUITES, Case, Suite, case_scenarios, load_suite
from .tables import compact_markdown, format_table, markdown_table
from .targets import NOMINAL_SLACK_UM, REST_UM, Target, targets

__all__ = ["Case", "DEFAULT_SUITE", "KINDS", "NOMINAL_SLACK_UM", "REST_UM", "SUITES", "Scorecard", "Suite", "Target",
           "case_scenarios", "compact_markdown", "format_table", "load_suite", "markdown_table", "score", "targets"]
