"""The paper's numbers, converted to SI once, here and nowhere else.

Source: "Adaptive control for a piezoelectric-actuating table based on LuGre friction model with
functional approximation compensation" (the text is in ``shared/paper/``; ``NOTES.md`` there explains
how to read it).  The paper prints its identified friction table and its gains without units.  The
consistent reading (NOTES.md) is: forces in volts of command with Kf = Kc = 1 N/V (so 1 V == 1 N),
lengths in mm, time in s.  Every value below is given twice: as printed, and in SI.

This module is part of ``fmu_common``, the package bundled into every FMU (and installed with pztsim),
so that the conversion exists exactly once.  It must stay dependency-free.  The paper's reported
results (report data, not model data) are in ``pztsim/paper_results.py``.
"""

MM = 1e-3  # m per mm

# --- Section III, eq (5): identified steady-state friction of the x axis (HR2 motor) -----------------
# printed:        alpha0 [V]  alpha1 [V]  sigma2 [V/(mm/s)]  vs [mm/s]
#   v > 0         0.6113      0.0699      0.0108             0.1035
#   v < 0         0.6337      0.1349      0.019              0.1837
# SI (Kf = 1 N/V): alpha0, alpha1 in N; sigma2 in N s/m (= V/(mm/s) * 1e3); vs in m/s (= mm/s * 1e-3).
KF_PAPER = 1.0  # N/V, "the Kf value of the PZT data sheet" (not printed; NOTES.md: volts == newtons)

X_IDENTIFIED = {
    "pos": {"alpha0": 0.6113, "alpha1": 0.0699, "sigma2": 0.0108 / MM, "vs": 0.1035 * MM},
    "neg": {"alpha0": 0.6337, "alpha1": 0.1349, "sigma2": 0.019 / MM, "vs": 0.1837 * MM},
}

# --- Section III: measured dead-zone offset band and the slope past it ---------------------------------
DEAD_ZONE_BAND_V = {
    "x": {"pos": (0.61, 0.65), "neg": (0.67, 0.75)},
    "y": {"pos": (1.80, 1.93), "neg": (1.68, 1.74)},
}
# "each 0.1 V extra control voltage will cause about 7 mm/s (x), about 4.6 mm/s (y)"
SPEED_PER_0P1V = {"x": 7.0 * MM, "y": 4.6 * MM}  # m/s per 0.1 V past the dead zone

# --- Section II: the rig ------------------------------------------------------------------------------
U_MAX = 10.0  # V, driver command range -10..+10 V
V_MAX = 250.0 * MM  # m/s, maximum speed of the motor
TRAVEL = 100.0 * MM  # m, encoder range and travel
ENCODER_RESOLUTION = 0.1e-6  # m
SAMPLE_RATE = 400.0  # Hz
SAMPLE_TIME = 1.0 / SAMPLE_RATE  # s

# --- Section IV, eqs (7)-(8): the model-based PID --------------------------------------------------------
# printed Kp = 10, KD = 0.007, KI = 0.0002 in V/mm, V/(mm/s), V/(mm s)
PID_GAINS = {"Kp": 10.0 / MM, "KD": 0.007 / MM, "KI": 0.0002 / MM}  # V/m, V s/m, V/(m s)

# --- Table 1: the adaptive FAT controller ---------------------------------------------------------------
# A = [[0, 1], [-8/m, -0.004/m]]: k0 = 8 V/mm, k1 = 0.004 V/(mm/s) with Kc = 1 N/V
FAT_TABLE1 = {
    "m": 0.1425,  # kg ("m = 0.1425 kg")
    "Kc": 1.0,  # N/V
    "k0": 8.0 / MM,  # N/m
    "k1": 0.004 / MM,  # N s/m
    "Qf_inv": 10.0,  # printed 10 * I (17 x 17); unit convention documented in docs/controllers.md
    "sigma_f": 0.1,  # 1/s
    "n_basis": 17,
}

# --- Section V: the runs ---------------------------------------------------------------------------------
CUBIC_SPEEDS = (2.0 * MM, 5.0 * MM)  # m/s, average speed of the cubic moves
SINE_AMPLITUDE = 1.0 * MM  # m
SINE_FREQUENCY = 0.5  # Hz
