"""The runs the docs quote: variants of the laws' parameters, each run on a case set (cases.py) by
``python -m experiments.honest_comparisons variants``."""

from __future__ import annotations

from .cases import DEFAULT_LAWS

# tag -> (what it is, laws, --fat overrides, --pid overrides); ``python -m experiments.honest_comparisons
# variants`` runs each on a set into results/<set>_<tag>.json.  "final": every law; the shared parts change on
# both laws (the frozen twin and the PID are part of the comparison); the adaptation's on "fat" alone (the
# frozen twin and the PID do not depend on them: tables.py takes them from the final run).  The c_d and basis
# variants keep the learning rate lambda = Qf_inv |Z|^2 Kc Q11 / (2 k0^2) of the default (Qf_inv |Z|^2 = 200).
ALL_LAWS = ("fat", "fat-frozen", "pid-fair", "fat-old", "fat-old-frozen", "pid-old", "fat-paper", "pid-paper")


def _both(**kw):
    return dict(kw), dict(kw)


VARIANTS = {
    "final": ("every law", ALL_LAWS, {}, {}),
    "fvd75": ("f_vd = 75 Hz", DEFAULT_LAWS, *_both(f_vd=75.0)),
    "fvd300": ("f_vd = 300 Hz", DEFAULT_LAWS, *_both(f_vd=300.0)),
    "fvd0": ("f_vd = 0 (the shared 20 Hz estimate)", DEFAULT_LAWS, *_both(f_vd=0.0)),
    "sg0": ("stick_gain = 0 (eq (8) as published)", DEFAULT_LAWS, *_both(stick_gain=0.0)),
    "sg025": ("stick_gain = 0.25", DEFAULT_LAWS, *_both(stick_gain=0.25)),
    "sg1": ("stick_gain = 1", DEFAULT_LAWS, *_both(stick_gain=1.0)),
    "fv0": ("friction_velocity = 0 (v_hat)", DEFAULT_LAWS, *_both(friction_velocity=0)),
    "fmax1": ("f_max = 1.0 x the identified static friction", DEFAULT_LAWS, *_both(f_max_factor=1.0)),
    "fmax1.4": ("f_max = 1.4 x", DEFAULT_LAWS, *_both(f_max_factor=1.4)),
    "rel1": ("breakaway_release = 1", DEFAULT_LAWS, *_both(breakaway_release=1)),
    "q10": ("Qf_inv = 10 (lambda 1.17 /s)", ("fat",), {"Qf_inv": 10.0}, {}),
    "q40": ("Qf_inv = 40 (lambda 4.7 /s)", ("fat",), {"Qf_inv": 40.0}, {}),
    "cd1": ("c_d = 1 (rho 0; Qf_inv 100)", ("fat",), {"c_d": 1.0, "Qf_inv": 100.0}, {}),
    "cd2": ("c_d = 2 (rho 0.6; Qf_inv 40)", ("fat",), {"c_d": 2.0, "Qf_inv": 40.0}, {}),
    "cd5": ("c_d = 5 (rho 0.92; Qf_inv 7.692)", ("fat",), {"c_d": 5.0, "Qf_inv": 7.692}, {}),
    "def0": ("de_filtered = 0", ("fat",), {"de_filtered": 0}, {}),
    "basis1": ("basis = 1 (fb5dd79's F(t) + c_d d; Qf_inv 11.11)", ("fat",), {"basis": 1, "Qf_inv": 11.11}, {}),
    "vdir1": ("v_dir = 0.1 mm/s", ("fat",), {"v_dir": 1e-4}, {}),
    "vdir4": ("v_dir = 0.4 mm/s", ("fat",), {"v_dir": 4e-4}, {}),
    "sig0": ("sigma_f = 0", ("fat",), {"sigma_f": 0.0}, {}),
    "sig01": ("sigma_f = 0.01 /s", ("fat",), {"sigma_f": 0.01}, {}),
}
SHARED_VARIANTS = ("fvd75", "fvd300", "fvd0", "sg025", "sg1", "sg0", "fv0", "fmax1", "fmax1.4", "rel1")
ADAPT_VARIANTS = ("q10", "q40", "cd2", "cd5", "cd1", "def0", "basis1", "vdir1", "vdir4", "sig0", "sig01")
