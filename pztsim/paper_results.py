"""The paper's reported results on the real rig: the reference column of `pztsim report`, never test literals.

Keyed by scenario and by the row of the law the paper ran: ``pid-lugre`` and ``pid-paper`` (eqs 7-8 as
written) and ``fat-paper`` (Table 1); the project's fair rows (pid-karnopp, fat, fat-frozen) are not the
paper's and get no entry.
"""

PAPER_LAWS = ("pid-lugre", "pid-paper", "fat-paper")

PAPER_RESULTS = {
    "x_sine_1mm_0p5hz": {
        "pid-lugre": "error peaks at velocity reversals, about 80 um",
        "pid-paper": "reversal peaks down to about 30 um",
    },
    "x_cubic_2mms": {"pid-paper": "steady state < 5 um, mid-move lag 18 um, 12 um start-up oscillation"},
    "x_cubic_5mms": {
        "pid-paper": "mid-move lag 70 um, 20 um oscillation at start and settling",
        "fat-paper": "steady state < 0.3 um, learning-period error < 20 um, mid-move lag < 10 um",
    },
    "y_sine_1mm_0p5hz": {"fat-paper": "error within 35 um, steady state 0.5 um"},
    "y_cubic_5mms": {"fat-paper": "tracking error within 20 um, final error < 0.3 um (conclusion, both axes)"},
}
