"""One case, one law: the moves' peaks and the last 0.8 s, which the docs' diagnoses quote.

    python -m experiments.honest_comparisons diag heldout2 h041 fat
    python -m experiments.honest_comparisons diag committed y_cubic_5mms fat-frozen
    python -m experiments.honest_comparisons diag heldout h043 fat f_max_factor=1.0

Per move: the peak error, when it happens (from the move's start), v_ref there, f_hat at the move's first and
last sample, the friction estimate in use and the plant's friction at the peak.  Then every 20th sample of
the last 0.8 s (the rest).  NAME=VALUE pairs override the law's parameters (as ``--fat``/``--pid`` do).
"""

from __future__ import annotations

import numpy as np

import pztsim

from . import cases as C


def diagnose(set_name: str, prefix: str, law: str, overrides=()) -> str:
    case = next((c for c in C.SETS[set_name]() if c.name.startswith(prefix)), None)
    if case is None:
        raise ValueError(f"no case of set {set_name!r} starts with {prefix!r}")
    over = C.parse_overrides(overrides)
    scn, label = C.scenario(case, law, over, over)
    r = pztsim.run(scn, backend="plain").runs[label]
    if scn.two_axes:
        raise ValueError(f"{case.name}: a two-axis case; diag reads one axis")
    d = r.data
    t, e = d["time"], (d["x_ref"] - d["x"]) * 1e6
    lines = [f"{case.name} {law} max {r.metrics['max_abs_error_m'] * 1e6:.2f} um, moves "
             f"{[round(m['max_abs_error_m'] * 1e6, 2) for m in r.metrics['moves']]}"]
    for m in r.metrics["moves"]:
        ts, te = m["start_s"], m["end_s"]
        sel = (t >= ts) & (t < te)
        idx = np.nonzero(sel)[0][np.argmax(np.abs(e[sel]))]
        first, last = np.searchsorted(t, ts), np.searchsorted(t, te) - 1
        lines.append(f" move {ts:.2f}-{te:.2f} s: peak {e[idx]:+.2f} um at {t[idx] - ts:.3f} s, v_ref "
                     f"{d['v_ref'][idx] * 1e3:+.2f} mm/s; f_hat first/last {d['f_hat'][first]:+.4f} / "
                     f"{d['f_hat'][last]:+.4f} N; at the peak F_hat {d['F_hat'][idx]:+.3f} N, plant friction "
                     f"{d['F_friction'][idx]:+.3f} N")
    for i in np.nonzero(t >= t[-1] - 0.8)[0][::20]:
        lines.append(f"   t {t[i]:.3f} e {e[i]:+.2f} um, x_true - x_ref {(d['x_true'][i] - d['x_ref'][i]) * 1e6:+.2f} um, "
                     f"v_ref {d['v_ref'][i] * 1e3:+.3f} mm/s, u {d['u'][i]:+.4f} V, F_hat {d['F_hat'][i]:+.4f}, "
                     f"f_hat {d['f_hat'][i]:+.4f}, plant friction {d['F_friction'][i]:+.4f} N")
    return "\n".join(lines)
