"""PZTStage parameters: names, units, descriptions, and the x (HR2) and y (HR4) presets.

The x preset is the FMU's default.  Scenario files name a preset with ``[plant] preset = "x"`` or
``"y"`` and may override any parameter by its FMU name.  Every value is SI.  The choices that the
paper leaves open are justified here and in docs/plant.md; tests/test_plant_rig.py checks that the
x preset reproduces the paper's measured dead-zone band and velocity-per-voltage slope.
"""

from fmu_common import paper

# name: (unit, description).  Order = the FMU's variable order.
PARAMETERS = {
    "M": ("kg", "Moving mass"),
    "Kf": ("N/V", "Driver force constant"),
    "Kfv": ("N.s/m", "Driver velocity damping"),
    "u_max": ("V", "Command saturation (|u| <= u_max)"),
    "v_max": ("m/s", "Speed at which the drive force has drooped to zero (0 = no droop)"),
    "sigma0": ("N/m", "LuGre bristle stiffness"),
    "sigma1": ("N.s/m", "LuGre bristle damping"),
    "sigma1_vd": ("m/s", "Velocity scale of sigma1*exp(-(v/vd)^2) (0 = constant sigma1)"),
    "Fc_pos": ("N", "Coulomb friction, v > 0"),
    "Fs_pos": ("N", "Static friction, v > 0"),
    "vs_pos": ("m/s", "Stribeck velocity, v > 0"),
    "sigma2_pos": ("N.s/m", "Viscous friction, v > 0"),
    "Fc_neg": ("N", "Coulomb friction magnitude, v < 0"),
    "Fs_neg": ("N", "Static friction magnitude, v < 0"),
    "vs_neg": ("m/s", "Stribeck velocity, v < 0"),
    "sigma2_neg": ("N.s/m", "Viscous friction, v < 0"),
    "encoder_resolution": ("m", "Encoder quantum of the output x (0 = ideal)"),
    "offset_ripple": ("1", "Relative amplitude of the friction level's variation with position"),
    "offset_ripple_period": ("m", "Spatial period of the friction level's variation"),
    "offset_drift_rate": ("1/s", "Relative drift rate of the friction level"),
    "x0": ("m", "Initial position (at rest, bristles relaxed)"),
    "x_min": ("m", "Lower travel limit (hard stop)"),
    "x_max": ("m", "Upper travel limit (hard stop)"),
    "rtol": ("1", "Relative tolerance of the internal integrator"),
    "atol_x": ("m", "Absolute position tolerance of the internal integrator"),
    "encoder_noise": ("m", "Encoder noise: rms of the Gaussian noise added to x before quantization (0 = none)"),
    "noise_seed": ("", "Seed of the encoder noise stream (whole number, 0 .. 2^31 - 1)"),
    "integrator": ("", "Internal integrator: 0 = Dormand-Prince 5(4), 1 = exponential Rosenbrock exprb43, 2 = exprb43 where stiff"),
}

INTEGER_PARAMETERS = ("noise_seed", "integrator")  # FMI Integer parameters; every other plant parameter is a Real

_x = paper.X_IDENTIFIED

# x axis, HR2 motor.  Friction Fc, Fs, vs = the paper's identified table (paper.py); sigma2 with the
# driver's damping and droop is the paper's sigma2 (below).
#  - M: the paper's "known mass" of Table 1.
#  - The dead zone (docs/plant.md, "Dead zone"): the paper raises the command slowly from zero and
#    notes the voltage "when it begins to move".  Here: a slow ramp at 400 Hz, and the dead zone is
#    the command at which the encoder has left its start by 10 um (100 counts, about three presliding
#    lengths Fs/sigma0).  Under a slowly rising force F < g a LuGre stage creeps quasi-statically,
#    x(F) = -(g/sigma0) ln(1 - F/g), so the criterion gives F_10um = g (1 - exp(-10 um sigma0 / g)),
#    with g = Fs times the friction level: a point between Fc and Fs, where the paper's measured band
#    lies (NOTES.md: alpha0 and alpha0 + alpha1 bracket it), and independent of the ramp rate.
#    Gross sliding starts only near Fs itself (0.67 / 0.76 V at L = 1): above the band, so the
#    criterion has to count the creep, and sigma0 sets where in [Fc, Fs] the 10 um are reached.
#  - sigma0 = 2.0e5 N/m: 10 um sigma0 = 2 N puts F_10um at 0.947 Fs on both directions: 0.646 and
#    0.712 V at L = 1, against the centres 0.63 and 0.71 V of the measured bands (one number for
#    both directions; the least-squares value over the four band edges is 1.9e5, docs/plant.md).
#    Presliding range Fs/sigma0 = 3.4 um (v > 0), 3.8 um (v < 0).
#  - offset_ripple 3.5 % over a 10 mm period: along one period the dead zone spans 0.627-0.663 V
#    (v > 0) and 0.691-0.731 V (v < 0) against the paper's 0.61-0.65 and 0.67-0.75 V (every edge
#    within 0.022 V; tests/test_plant_rig.py measures it and checks it against the creep law).
#  - sigma1 = sqrt(sigma0 M) = 169 N s/m: stuck mass-bristle mode sqrt(sigma0/M) = 1185 rad/s
#    (189 Hz) damped to zeta = (sigma1 + sigma2 + Kfv)/(2 sqrt(sigma0 M)) ~ 0.52.  It meets the
#    dissipativity bound sigma1^2 |v| <= 4 g(v) (sigma1 + sigma2) (docs/plant.md) for |v| < 15 mm/s,
#    above every scenario speed; sigma1_vd makes it hold at all speeds.
#  - Kfv = 4 N s/m (the driver's velocity damping of Fig. 2; the paper gives no value) and the droop to
#    v_max = 250 mm/s stay on, but they are part of the paper's measured sigma2, not added to it: the
#    paper identified the total steady-state force Kf u at constant speed, so its sigma2 (10.8 / 19 N s/m)
#    already holds the driver's damping and the droop.  The plant's own viscous friction is what is left:
#    sigma2 = 3.57 / 11.06 N s/m, chosen so that eq (5) fitted to the plant's steady-state curve
#    Kf u = (g(v) + (sigma2 + Kfv) v) / (1 - v/v_max) over the identification's speeds (0.14 .. 20 mm/s)
#    gives the paper's sigma2 (first order: paper's sigma2 - Kfv - Fc/v_max = 4.35 / 12.47; the droop's
#    slope Kf u/v_max grows with the command along the curve).  So identifying this plant gives back the
#    paper's table (tests/test_identify.py), and past the dead zone the incremental slope
#    Kf (1 - v/v_max) / (sigma2 + Kfv + Kf u/v_max) is 8.7 / 5.1 mm/s per 0.1 V, 6.9 on average: the
#    paper's "each 0.1 V extra control voltage will cause about 7 mm/s" (tests/test_plant_rig.py), as its own
#    table gives it (1/sigma2 = 9.3 / 5.3).  The loop damping the controllers see from the plant,
#    sigma2 + Kfv + droop, is the paper's sigma2.
X_PRESET = {
    "M": paper.FAT_TABLE1["m"],
    "Kf": paper.KF_PAPER,
    "Kfv": 4.0,
    "u_max": paper.U_MAX,
    "v_max": paper.V_MAX,
    "sigma0": 2.0e5,
    "sigma1": 169.0,
    "sigma1_vd": 0.0,
    "Fc_pos": _x["pos"]["alpha0"],
    "Fs_pos": _x["pos"]["alpha0"] + _x["pos"]["alpha1"],
    "vs_pos": _x["pos"]["vs"],
    "sigma2_pos": 3.57,  # the paper's 10.8 less Kfv and the droop, above
    "Fc_neg": _x["neg"]["alpha0"],
    "Fs_neg": _x["neg"]["alpha0"] + _x["neg"]["alpha1"],
    "vs_neg": _x["neg"]["vs"],
    "sigma2_neg": 11.06,  # the paper's 19 less Kfv and the droop
    "encoder_resolution": paper.ENCODER_RESOLUTION,
    "offset_ripple": 0.035,
    "offset_ripple_period": 0.010,
    "offset_drift_rate": 0.0,
    "x0": 0.0,
    "x_min": -paper.TRAVEL / 2,
    "x_max": paper.TRAVEL / 2,
    "rtol": 1e-9,
    "atol_x": 1e-11,
    # encoder noise: off (the rig's noise is not given by the paper); a scenario sets its rms and seed
    "encoder_noise": 0.0,
    "noise_seed": 0,
    # the integrator (docs/plant.md, "Integrator"): 0 = the Dormand-Prince pair; 2 (exprb43 where the bristle mode
    # is stiff for the pair) is 16 % cheaper in stick-slip, the same floats in closed loop, but moves committed
    # chaotic results (a hunting loop's end state), so it is opt-in
    "integrator": 0,
}

# y axis, HR4 motor.  The paper prints only the dead zone (+1.80..1.93 V, -1.68..-1.74 V) and the
# slope (about 4.6 mm/s per 0.1 V); everything else is chosen, with the x axis's reading of both:
#  - M = 0.40 kg: the y slide carries the whole x axis (slide, HR2 motor, its mount).
#  - sigma0 = 5.6e5 N/m: the same presliding range Fs/sigma0 (3.2-3.6 um) as x; sigma1 = sqrt(sigma0 M).
#  - Fs = 2.00 / 1.79 N: the 10 um creep criterion puts F_10um = Fs (1 - exp(-10 um sigma0 / Fs)) at
#    1.88 / 1.71 V, the centres of the measured bands.  Fc = 1.80 / 1.60 N: Fc/Fs about 0.9, like x.
#  - offset_ripple 3 %: the two measured bands are 7 % and 3.5 % wide; one ripple for both gives
#    1.834-1.922 V (v > 0) and 1.667-1.754 V (v < 0), every edge within 0.035 V of the paper's.
#  - vs: not measurable from the paper; x's values are kept.
#  - sigma2 = 4.66 / 17.56 N s/m, read like x: the paper's "about 4.6 mm/s" per 0.1 V is the incremental
#    slope, and the total steady-state viscous slope (sigma2 + Kfv + droop, what an identification sees)
#    is x's identified pair 10.8 / 19 N s/m scaled by 7.3 / 4.6 (x's slope over y's): 17.1 / 30.2 N s/m,
#    0.1 V / 17.1 = 5.8 and 0.1 V / 30.2 = 3.3 mm/s, 4.6 on average (measured 5.6 / 3.3, 4.5), with x's asymmetry between the
#    directions (the only friction table the paper prints).  The plant's own sigma2 is that total less Kfv
#    and the droop, fitted as for x (first order 5.9 / 19.8).  (A symmetric-ish 20 / 24 N s/m meets the
#    slope as well but left the y sine's FAT 1.0 um from rest at the end: docs/plant.md.)
Y_PRESET = dict(
    X_PRESET,
    M=0.40,
    sigma0=5.6e5,
    sigma1=473.0,
    Fc_pos=1.80,
    Fs_pos=2.00,
    sigma2_pos=4.66,
    Fc_neg=1.60,
    Fs_neg=1.79,
    sigma2_neg=17.56,
    offset_ripple=0.03,
)

PRESETS = {"x": X_PRESET, "y": Y_PRESET}
DEFAULTS = X_PRESET
