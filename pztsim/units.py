"""Unit constants, one convention everywhere: a constant is the size of the unit in SI.

    value_si = value_in_unit * UNIT        (5 * MM   -> 0.005 m)
    value_in_unit = value_si / UNIT        (0.005 / MM -> 5.0 mm)

Every quantity inside pztsim, its FMUs, scenario and result files is SI; these constants are used only
where a number is shown to a person (tables, figure axes) or where a default is easier to read in mm.
"""

MM = 1e-3  # m per mm
UM = 1e-6  # m per um
NM = 1e-9  # m per nm
MM_S = 1e-3  # m/s per mm/s


def fixed(value: float, digits: int) -> str:
    """``value`` with ``digits`` decimals for a table, in 3 significant digits beyond 1e9 (a command of 1e300 V
    printed 300 digits and made the table 500 characters wide)."""
    return f"{value:.{digits}f}" if abs(value) < 1e9 else f"{value:.3g}"
