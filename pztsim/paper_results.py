"""The paper's reported results on the real rig: the reference column of `pztsim report`, never test literals."""

PAPER_RESULTS = {
    "x_sine_1mm_0p5hz": {
        "pid-lugre": "error peaks at velocity reversals, about 80 um",
        "pid-karnopp": "reversal peaks down to about 30 um",
    },
    "x_cubic_2mms": {"pid-karnopp": "steady state < 5 um, mid-move lag 18 um, 12 um start-up oscillation"},
    "x_cubic_5mms": {
        "pid-karnopp": "mid-move lag 70 um, 20 um oscillation at start and settling",
        "fat": "steady state < 0.3 um, learning-period error < 20 um, mid-move lag < 10 um",
    },
    "y_sine_1mm_0p5hz": {"fat": "error within 35 um, steady state 0.5 um"},
    "y_cubic_5mms": {"fat": "tracking error within 20 um, final error < 0.3 um (conclusion, both axes)"},
}
