"""The paper's reported results on the real rig: the reference column of `pztsim report`, never test literals.

Keyed by scenario and by the row of the law the paper ran: ``pid-lugre`` and ``pid-paper`` (eqs 7-8 as
written) and ``fat-paper`` (Table 1); the project's fair rows (pid-karnopp, fat, fat-frozen) are not the
paper's and get no entry.
"""

PAPER_LAWS = ("pid-lugre", "pid-paper", "fat-paper")

PAPER_RESULTS = {
    "x_sine_1mm_0p5hz": {
        "pid-lugre": "error peaks at velocity reversals, about 80 µm",
        "pid-paper": "reversal peaks down to about 30 µm",
    },
    "x_cubic_2mms": {"pid-paper": "steady state < 5 µm, mid-move lag 18 µm, 12 µm start-up oscillation"},
    "x_cubic_5mms": {
        "pid-paper": "mid-move lag 70 µm, 20 µm oscillation at start and settling",
        "fat-paper": "steady state < 0.3 µm, learning-period error < 20 µm, mid-move lag < 10 µm",
    },
    "y_sine_1mm_0p5hz": {"fat-paper": "error within 35 µm, steady state 0.5 µm"},
    "y_cubic_5mms": {"fat-paper": "tracking error within 20 µm, final error < 0.3 µm (conclusion, both axes)"},
}
