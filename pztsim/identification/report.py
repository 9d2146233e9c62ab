"""What an identification gives back: identified.json's dict, points.csv, dead_zone.csv, the figure, the table.

The figure draws the fit (it imports fit.py); the fit never imports this module.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..atomic import atomic_folder
from ..units import MM
from .fit import fit_constrained, fit_direction, speed_means, static_friction, steady_speeds, stribeck_curve
from .plan import DIRECTIONS, H, SIGN, Job

POINT_COLUMNS = ("direction", "speed_ref_m_per_s", "speed_m_per_s", "force_N", "force_std_N", "spread", "steady",
                 "sweep_position_m", "x_start_m", "x_end_m", "t_start_s")
DEAD_ZONE_COLUMNS = ("direction", "position_m", "break_away_V", "t_start_s", "static_friction_N", "sigma0_N_per_m",
                     "creep_samples", "creep_rms_m")


def summarize(job: Job, exp, creeps, wall_s: float) -> dict:
    """identified.json: {"pos": {alpha0, alpha1, sigma2, vs}, "neg": {...}} in SI, plus the rest.

    ``creeps``: the creep-law fit of each of ``exp.break_aways`` (same order)."""
    out = {}
    extra = {"ci95": {}, "residual_rms_N": {}, "n_points": {}, "speeds_fitted": {}, "n_unsteady": {}, "n_runs": {},
             "fit": {}, "static_friction": {}}
    for d in DIRECTIONS:
        v, F = speed_means(exp.points, d)
        mine = [c for b, c in zip(exp.break_aways, creeps) if b.direction == d]
        if mine:
            st = static_friction(mine)
            params, ci, rms, status = fit_constrained(v, F, st["Fs"], st["Fs_ci95"])
            status["method"] = "constrained: alpha1 = Fs - alpha0, Fs from the break-away ramps' creep"
            extra["static_friction"][d] = st
        else:
            params, ci, rms, status = fit_direction(v, F)
            status["method"] = "free: all four parameters of eq (5) (no break-away ramps in the plan)"
            extra["static_friction"][d] = None
        out[d] = params
        extra["ci95"][d] = ci
        extra["residual_rms_N"][d] = rms
        extra["n_points"][d] = len(v)
        extra["speeds_fitted"][d] = steady_speeds(exp.points, d)
        extra["n_unsteady"][d] = sum(1 for p in exp.points if p.direction == d and not p.steady)
        extra["n_runs"][d] = sum(1 for p in exp.points if p.direction == d)
        extra["fit"][d] = status
    out.update(extra)
    out["sigma0"] = {d: (st["sigma0"] if st else None) for d, st in extra["static_friction"].items()}
    dz = {}
    for d in DIRECTIONS:
        volts = [b.voltage for b in exp.break_aways if b.direction == d]
        dz[d] = ({"min_V": min(volts), "max_V": max(volts), "mean_V": float(np.mean(volts)),
                  "positions_m": [b.position for b in exp.break_aways if b.direction == d], "voltages_V": volts}
                 if volts else None)
    dz["criterion_m"] = job.plan.dead_zone_criterion
    dz["rate_V_per_s"] = job.plan.dead_zone_rate
    out["dead_zone"] = dz
    out["units"] = {"alpha0": "N", "alpha1": "N", "sigma2": "N.s/m", "vs": "m/s", "sigma0": "N/m"}
    out["meaning"] = ("eq (5) per direction, magnitudes, fitted to Kf * (steady command) at constant speeds, with "
                      "alpha0 + alpha1 = Fs from the creep of the break-away ramps: sigma2 includes the driver's "
                      "damping Kfv and droop Kf*|u|/v_max (docs/identification.md)")
    out["source"] = {"file": str(job.path), "name": job.name, "preset": job.preset, "overrides": job.overrides}
    plan = asdict(job.plan)
    for k in ("speeds", "dead_zone_positions", "positions"):
        plan[k] = list(plan[k])
    out["plan"] = plan
    out["simulated_s"] = exp.door.k * H
    out["wall_s"] = wall_s
    return out


def points_csv(points) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(POINT_COLUMNS)
    for p in points:
        w.writerow([p.direction, f"{p.speed_ref:.9g}", f"{p.speed:.9g}", f"{p.force:.9g}", f"{p.force_std:.6g}",
                    f"{p.spread:.6g}", int(p.steady), f"{p.position:.9g}", f"{p.x_start:.9g}", f"{p.x_end:.9g}",
                    f"{p.t_start:.6g}"])
    return buf.getvalue()


def dead_zone_csv(break_aways, creeps) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(DEAD_ZONE_COLUMNS)
    for b, c in zip(break_aways, creeps):
        w.writerow([b.direction, f"{b.position:.9g}", f"{b.voltage:.6g}", f"{b.time:.6g}", f"{c.g:.9g}",
                    f"{c.sigma0:.6g}", c.n, f"{c.rms:.3g}"])
    return buf.getvalue()


def write_results(result, out: Path, plots: bool = True) -> Path:
    """Assemble DIR/<name>/ in a temporary sibling, rename into place when complete (nothing on failure)."""
    out = Path(out)
    name = result.name
    with atomic_folder(out, name) as tmp:
        (tmp / "identified.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        (tmp / "points.csv").write_text(points_csv(result.points))
        (tmp / "dead_zone.csv").write_text(dead_zone_csv(result.break_aways, result.creeps))
        if plots:
            plot_identification(result, f"{name}: steady-state friction (eq 5)", tmp / "friction_velocity.png")
    return out / name


def format_summary(result) -> str:
    """The table `pztsim identify` prints: per direction the parameters, their 95 % intervals, the fit's rms,
    the points kept and the dead-zone band."""
    summary = result.summary if hasattr(result, "summary") else result
    lines = [f"{'dir':<4} {'alpha0 N':>10} {'alpha1 N':>10} {'sigma2 N.s/m':>13} {'vs mm/s':>9} {'rms mN':>7} "
             f"{'steady':>8} {'dead zone V':>13} {'Fs N':>8} {'sigma0 N/m':>11}"]
    for d in DIRECTIONS:
        p, ci = summary[d], summary["ci95"][d]
        dz = summary["dead_zone"][d]
        st = summary.get("static_friction", {}).get(d)
        band = f"{dz['min_V']:.3f}..{dz['max_V']:.3f}" if dz else "-"
        lines.append(f"{d:<4} {p['alpha0']:10.4f} {p['alpha1']:10.4f} {p['sigma2']:13.3f} {p['vs'] / MM:9.4f} "
                     f"{summary['residual_rms_N'][d] * 1e3:7.2f} "
                     f"{summary['n_runs'][d] - summary['n_unsteady'][d]:4d}/{summary['n_runs'][d]:<3d}"
                     f"{band:>14}" + (f" {st['Fs']:8.4f} {st['sigma0']:11.4g}" if st else ""))
        lines.append(f"{'+-':<4} {ci['alpha0']:10.4f} {ci['alpha1']:10.4f} {ci['sigma2']:13.3f} {ci['vs'] / MM:9.4f}"
                     + (f"{'':38} {st['Fs_ci95']:8.4f} {st['sigma0_ci95']:11.3g}" if st else ""))
    return "\n".join(lines)


def plot_identification(result, title: str, path: Path):
    """The paper's Fig 3 view.  Left: F vs v over both directions (signed, linear axes).  Right: magnitudes on
    a log speed axis, with the break-away bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = result.summary
    Kf = result.plant["Kf"]
    fig, ax = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    colors = {"pos": "C0", "neg": "C3"}
    for d in DIRECTIONS:
        s = SIGN[d]
        pts = [p for p in result.points if p.direction == d]
        ok = [p for p in pts if p.steady]
        bad = [p for p in pts if not p.steady]
        par = summary[d]
        v_all = np.array([p.speed for p in pts])
        vv = np.geomspace(max(v_all.min() / 3, 1e-7), v_all.max() * 1.1, 300)
        F = stribeck_curve(vv, par["alpha0"], par["alpha1"], par["sigma2"], par["vs"])
        label = (f"{d}: alpha0={par['alpha0']:.4f} N, alpha1={par['alpha1']:.4f} N, "
                 f"sigma2={par['sigma2']:.2f} N s/m, vs={par['vs'] / MM:.4f} mm/s")
        for a, sx in ((ax[0], s), (ax[1], 1.0)):
            a.plot(sx * np.array([p.speed for p in ok]) / MM, sx * np.array([p.force for p in ok]), "o",
                   color=colors[d], ms=4, label=f"{d}: steady points" if a is ax[1] else None)
            if bad:
                a.plot(sx * np.array([p.speed for p in bad]) / MM, sx * np.array([p.force for p in bad]), "x",
                       color=colors[d], ms=6, label=f"{d}: unsteady (left out)" if a is ax[1] else None)
            a.plot(sx * vv / MM, sx * F, "-", color=colors[d], lw=1, label=label if a is ax[0] else None)
        dz = summary["dead_zone"][d]
        if dz:
            ax[1].axhspan(dz["min_V"] * Kf, dz["max_V"] * Kf, color=colors[d], alpha=0.12)
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].axvline(0, color="k", lw=0.5)
    ax[0].set_xlabel("velocity [mm/s]")
    ax[0].set_ylabel("friction force = Kf * steady command [N]")
    ax[0].legend(loc="upper left", fontsize=7)
    ax[1].set_xscale("log")
    ax[1].set_xlabel("|velocity| [mm/s]")
    ax[1].set_ylabel("|friction force| [N]  (bands: break-away voltage x Kf)")
    ax[1].legend(loc="upper left", fontsize=7)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
