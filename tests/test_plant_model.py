"""The plain plant model (pztstage_model.model.PZTStageModel): equations, integrator, physics sanity.

The reference everywhere is independent of the code under test: the right-hand side below is written
from the equations of docs/plant.md (it imports nothing from pztstage_model but the parameter values),
and it is integrated by scipy's Radau at rtol 1e-10 with its analytic Jacobian.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pztstage_model import noise
from pztstage_model.model import ParameterError, PZTStageModel, _dense, _interp
from pztstage_model.presets import PRESETS, X_PRESET


# -- the independent reference ------------------------------------------------------------------------
def reference_rhs(p, u, F_ext=0.0):
    """(f, jac) of y = (x, v, z) for a held command u, from the equations alone.

        M dv/dt = Kf sat(u) max(0, 1 - sgn(u) v/v_max) - Kfv v + F_ext - F
        F = sigma0 z + sigma1(v) dz/dt + sigma2 v,   dz/dt = v - sigma0 |v| z / g
        g = (Fc + (Fs - Fc) exp(-(v/vs)^2)) (1 + ripple sin(2 pi x / period)) (1 + drift t)
    with (Fc, Fs, vs, sigma2) of v >= 0 or v < 0, sigma1(v) = sigma1 exp(-(v/vd)^2) if vd > 0.
    """
    s0, s1, M, Kf, Kfv = p["sigma0"], p["sigma1"], p["M"], p["Kf"], p["Kfv"]
    us = min(p["u_max"], max(-p["u_max"], u))
    su = 1.0 if us >= 0 else -1.0
    vmax, rip, per, drift, vd = (p["v_max"], p["offset_ripple"], p["offset_ripple_period"],
                                 p["offset_drift_rate"], p["sigma1_vd"])
    kr = 2 * math.pi / per if rip > 0 else 0.0

    def parts(t, y):
        x, v, z = y
        side = "pos" if v >= 0 else "neg"
        Fc, Fs, vs, s2 = p[f"Fc_{side}"], p[f"Fs_{side}"], p[f"vs_{side}"], p[f"sigma2_{side}"]
        L = (1 + rip * math.sin(kr * x)) * (1 + drift * t)
        e = math.exp(-(v / vs) ** 2)
        g = (Fc + (Fs - Fc) * e) * L
        zd = v - s0 * abs(v) * z / g
        s1v = s1 * math.exp(-(v / vd) ** 2) if vd > 0 else s1
        F = s0 * z + s1v * zd + s2 * v
        fac = 1 - su * v / vmax if vmax > 0 else 1.0
        drive = Kf * us * fac if fac > 0 else 0.0
        ddrive = -Kf * us * su / vmax if (vmax > 0 and fac > 0) else 0.0
        return x, v, z, Fs - Fc, vs, s2, L, e, g, zd, s1v, F, drive, ddrive

    def f(t, y):
        x, v, z, dF, vs, s2, L, e, g, zd, s1v, F, drive, ddrive = parts(t, y)
        return [v, (drive - Kfv * v + F_ext - F) / M, zd]

    def jac(t, y):
        x, v, z, dF, vs, s2, L, e, g, zd, s1v, F, drive, ddrive = parts(t, y)
        g0 = g / L
        gx = g0 * rip * kr * math.cos(kr * x) * (1 + drift * t)
        gv = dF * e * (-2 * v / vs ** 2) * L
        sg = 1.0 if v >= 0 else -1.0
        zd_z = -s0 * abs(v) / g
        zd_v = 1 - s0 * sg * z / g + s0 * abs(v) * z * gv / g ** 2
        zd_x = s0 * abs(v) * z * gx / g ** 2
        s1v_v = s1v * (-2 * v / vd ** 2) if vd > 0 else 0.0
        F_x, F_v, F_z = s1v * zd_x, s1v * zd_v + s1v_v * zd + s2, s0 + s1v * zd_z
        return [[0, 1, 0], [-F_x / M, (ddrive - Kfv - F_v) / M, -F_z / M], [zd_x, zd_v, zd_z]]

    return f, jac


def radau_held(p, commands, H, y0=(0.0, 0.0, 0.0)):
    """Radau (rtol 1e-10, analytic Jacobian) over a command held for H seconds each; states at k H."""
    y = np.array(y0, dtype=float)
    ys = [y.copy()]
    for k, u in enumerate(commands):
        f, jac = reference_rhs(p, u)
        sol = solve_ivp(f, (k * H, (k + 1) * H), y, method="Radau", jac=jac, rtol=1e-10,
                        atol=[1e-12, 1e-10, 1e-13])
        assert sol.success, sol.message
        y = sol.y[:, -1]
        ys.append(y.copy())
    return np.array(ys)


def stick_slip_command(t):
    """Sticks, breaks away, slips and reverses on the x preset (break-away 0.63..0.73 V)."""
    return 0.95 * math.sin(2 * math.pi * 0.25 * t) + 0.1 * math.sin(2 * math.pi * 1.7 * t)


# -- the right-hand side ----------------------------------------------------------------------------------
RHS_CASES = {
    "x-preset": {},
    "y-preset": dict(PRESETS["y"]),
    "all-options": dict(offset_drift_rate=2e-3, sigma1_vd=2e-3, F_ext_=0.05),
    "saturated": dict(u_=12.0),
}


def rhs_case(case):
    """(parameters, model, u, F_ext) of RHS_CASES[case]: the x preset with the case's parameters, the model's
    command and external force set."""
    opts = dict(RHS_CASES[case])
    u = opts.pop("u_", 0.8)
    F_ext = opts.pop("F_ext_", 0.0)
    p = dict(X_PRESET, **opts)
    m = PZTStageModel(**p)
    m.u, m.F_ext = u, F_ext
    return p, m, u, F_ext


@pytest.mark.parametrize("case", list(RHS_CASES), ids=list(RHS_CASES))
def test_fast_rhs_equals_readable_rhs_and_independent_rhs(case):
    p, m, u, F_ext = rhs_case(case)
    rng = np.random.default_rng(7)
    fast = {d: m._fast_rhs(d) for d in (1, -1)}
    for _ in range(300):
        t = rng.uniform(0, 50)
        x = rng.uniform(-0.04, 0.04)
        v = rng.choice([1, -1]) * 10 ** rng.uniform(-7, math.log10(0.3))  # up to past v_max = 0.25
        z = rng.uniform(-1, 1) * p["Fs_neg"] / p["sigma0"]
        d = 1 if v > 0 else -1
        ref = reference_rhs(p, u, F_ext)[0](t, (x, v, z))
        np.testing.assert_allclose(m.rhs(t, x, v, z, d), ref, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(fast[d](t, x, v, z), ref, rtol=1e-11, atol=1e-12)


def test_continuous_extension_is_exact_for_quartic_solutions():
    # y' = t^3 has y = t^4 / 4: a 4th-order continuous extension reproduces it at every fraction
    t0, h = 0.3, 0.7
    c = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)  # stage nodes k1..k7 (k7 = FSAL at t0 + h)
    k = [(t0 + ci * h) ** 3 for ci in c]
    coeffs = _dense(k[0], k[2], k[3], k[4], k[5], k[6])
    for th in np.linspace(0, 1, 11):
        exact = ((t0 + th * h) ** 4 - t0 ** 4) / 4
        assert _interp(0.0, h, coeffs, th) == pytest.approx(exact, rel=1e-13, abs=1e-15)


# -- accuracy against Radau -------------------------------------------------------------------------------
H_CMD = 0.01  # the command is held for 10 ms: every tested communication step divides it
T_RUN = 10.0


@pytest.fixture(scope="module")
def stick_slip_reference():
    """Radau over the 10 s stick-slip-reversal run of the x preset: states at every 10 ms (~25 s)."""
    n = int(round(T_RUN / H_CMD))
    commands = [stick_slip_command(k * H_CMD) for k in range(n)]
    return commands, radau_held(dict(X_PRESET), commands, H_CMD)


@pytest.mark.slow
def test_reference_run_sticks_slips_and_reverses(stick_slip_reference):
    _, ys = stick_slip_reference
    v = ys[:, 1]
    assert np.mean(np.abs(v) < 1e-5) > 0.2  # stuck a fifth of the time or more
    assert np.max(np.abs(v)) > 0.015  # and slides well past the Stribeck region
    assert np.count_nonzero(np.diff(np.sign(v[np.abs(v) > 1e-3])) != 0) >= 4  # in both directions


INTEGRATORS = {"dopri": 0, "exprb43": 1, "auto": 2}  # the plant parameter `integrator` (docs/plant.md)


@pytest.mark.slow
@pytest.mark.parametrize("integrator", list(INTEGRATORS.values()), ids=list(INTEGRATORS))
@pytest.mark.parametrize("h", [1e-4, 5e-4, 2.5e-3, 1e-2], ids=["0.1ms", "0.5ms", "2.5ms", "10ms"])
def test_position_within_10nm_of_radau_for_any_communication_step(stick_slip_reference, h, integrator):
    commands, ys = stick_slip_reference
    m = PZTStageModel(integrator=integrator)
    per = int(round(H_CMD / h))
    xs = [m.x]
    for u in commands:
        m.u = u
        for _ in range(per):
            m.step(h)
        xs.append(m.x)
    err = np.max(np.abs(np.array(xs) - ys[:, 0]))
    print(f"integrator {integrator}, h = {h * 1e3:g} ms: max |x - x_radau| = {err * 1e9:.3f} nm, {m.n_substeps / (len(commands) * per):.2f}"
          " substeps per step")
    np.testing.assert_allclose(xs, ys[:, 0], rtol=0, atol=10e-9)


# -- physics sanity ---------------------------------------------------------------------------------------
def varied_command(t):
    """Presliding, stick-slip, fast slides near the droop limit and reversals, in 12 s."""
    if t < 4:
        return stick_slip_command(t)
    if t < 8:
        return 3.0 * math.sin(2 * math.pi * 0.5 * t)
    return 0.6 * math.sin(2 * math.pi * 3.0 * t) + 0.3 * math.sin(2 * math.pi * 0.3 * t)


def test_bristle_deflection_stays_within_max_g_over_sigma0():
    p = dict(X_PRESET, offset_drift_rate=5e-3)
    m = PZTStageModel(**p)
    g_max = max(p["Fs_pos"], p["Fs_neg"]) * (1 + p["offset_ripple"]) * (1 + p["offset_drift_rate"] * 12.0)
    bound = g_max / p["sigma0"]
    z_abs = []
    for k in range(24000):  # 0.5 ms steps
        m.u = varied_command(k * 5e-4)
        m.step(5e-4)
        z_abs.append(abs(m.z))
    assert np.all(np.isfinite(z_abs))
    assert max(z_abs) <= bound * (1 + 1e-12)
    assert max(z_abs) >= 0.8 * bound  # the run does load the bristles close to the bound


def _power_trace(p, command, T, h=1e-4):
    """Sampled friction power F v and the stored energy sigma0 z^2 / 2 along a run."""
    m = PZTStageModel(**p)
    n = int(round(T / h))
    pw, stored = np.empty(n + 1), np.empty(n + 1)
    pw[0], stored[0] = m.friction_now() * m.v, 0.0
    for k in range(n):
        m.u = command((k + 0.5) * h)
        m.step(h)
        pw[k + 1] = m.friction_now() * m.v
        stored[k + 1] = 0.5 * p["sigma0"] * m.z ** 2
    return pw, stored


@pytest.mark.parametrize("amplitude", [0.3, 0.75, 1.5], ids=["presliding", "stick-slip", "sliding"])
def test_friction_does_no_net_work_on_the_stage_over_a_cycle(amplitude):
    # a 2 Hz command: after two settling periods, the friction's work on the stage over each of the
    # next two periods must be negative (it dissipates), in presliding, stick-slip and full sliding
    p = dict(X_PRESET, encoder_resolution=0.0)
    f = 2.0
    pw, _ = _power_trace(p, lambda t: amplitude * math.sin(2 * math.pi * f * t), 4 / f)
    n = len(pw) // 4
    for cycle in (2, 3):
        seg = pw[cycle * n:(cycle + 1) * n + 1]
        work_on_stage = -np.trapezoid(seg, dx=1e-4)
        scale = np.trapezoid(np.abs(seg), dx=1e-4)
        assert scale > 0
        assert work_on_stage < -1e-3 * scale  # clearly dissipative, not merely zero


def test_friction_satisfies_the_dissipation_inequality_at_every_instant():
    # below |v| = 4 g (sigma1 + sigma2) / sigma1^2 (~15 mm/s on x) LuGre is dissipative with storage
    # sigma0 z^2/2: the energy taken from the stage up to any t covers the energy stored in the bristles
    p = dict(X_PRESET, encoder_resolution=0.0)
    pw, stored = _power_trace(p, lambda t: 0.7 * math.sin(2 * math.pi * 1.0 * t), 3.0)
    absorbed = np.concatenate([[0.0], np.cumsum(0.5 * (pw[1:] + pw[:-1]) * 1e-4)])
    slack = absorbed - stored
    assert slack.min() >= -1e-3 * stored.max()


# -- hard stops, state, parameters ------------------------------------------------------------------------
@pytest.mark.parametrize("integrator", list(INTEGRATORS.values()), ids=list(INTEGRATORS))
def test_hard_stop_holds_the_slide_at_x_max_and_lets_it_leave(integrator):
    m = PZTStageModel(x_max=1e-3, integrator=integrator)
    m.u = 2.0
    for _ in range(400):
        m.step(2.5e-3)
        assert math.isfinite(m.x) and math.isfinite(m.v) and math.isfinite(m.z)
        assert m.x <= 1e-3
    assert m.x == 1e-3 and m.v == 0.0 and m.at_stop == 1 and m.stop_events == 1
    assert abs(m.z) <= m.p["Fs_neg"] * (1 + m.p["offset_ripple"]) / m.p["sigma0"]
    m.u = -2.0
    for _ in range(40):
        m.step(2.5e-3)
    assert m.x < 1e-3 - 1e-5 and m.v < 0 and m.at_stop == 0 and m.stop_events == 1


@pytest.mark.parametrize("integrator", list(INTEGRATORS.values()), ids=list(INTEGRATORS))
def test_get_set_state_replays_bit_identically(integrator):
    def run(model, k0, k1):
        out = []
        for k in range(k0, k1):
            model.u = stick_slip_command(k * 2.5e-3 + 0.4)
            model.step(2.5e-3)
            out.append((model.t, model.x, model.v, model.z, model.friction_now(), model.x_meas(), model.n_substeps))
        return out

    m = PZTStageModel(integrator=integrator)
    run(m, 0, 300)
    saved = m.get_state()
    first = run(m, 300, 700)
    fresh = PZTStageModel(integrator=integrator)  # a new object, as the FMU's setFMUstate builds one
    fresh.set_state(saved)
    assert run(fresh, 300, 700) == first
    assert len({x for _, x, *_ in first}) > 100  # the replayed stretch does move


BAD = [("M", 0.0, "parameter M"), ("M", -1.0, "parameter M"), ("sigma0", 0.0, "parameter sigma0"),
       ("Fs_pos", 0.5, "parameter Fs_pos"), ("Fs_neg", 0.6, "parameter Fs_neg"),
       ("encoder_resolution", -1e-7, "parameter encoder_resolution"), ("x_min", 0.06, "parameter x_min"),
       ("M", float("nan"), "parameter M"), ("encoder_noise", -1e-8, "parameter encoder_noise: expected >= 0"),
       ("encoder_noise", float("inf"), "parameter encoder_noise: expected a finite number"),
       ("noise_seed", 1.5, "parameter noise_seed: expected a whole number in 0 .. 2147483647"),
       ("noise_seed", -1, "parameter noise_seed: expected a whole number"),
       ("noise_seed", 2**31, "parameter noise_seed: expected a whole number"),
       ("integrator", 3, r"parameter integrator: expected 0 \(Dormand-Prince 5\(4\)\), 1 .*, got 3"),
       ("integrator", 0.5, "parameter integrator: expected 0"), ("integrator", -1, "parameter integrator")]


@pytest.mark.parametrize("name,value,message", BAD, ids=[f"{n}={v}" for n, v, _ in BAD])
def test_nonsensical_parameters_are_refused_naming_the_parameter(name, value, message):
    with pytest.raises(ParameterError, match=message):
        PZTStageModel(**{name: value})


def test_unknown_parameter_is_refused():
    with pytest.raises(ParameterError, match="unknown plant parameter.*'sigma3'"):
        PZTStageModel(sigma3=1.0)


# -- a long run ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_one_hour_closed_loop_run_at_400_hz_stays_finite():
    # 1.44 million steps of 2.5 ms: a PI position loop on the encoder tracks 1 mm at 0.5 Hz (the
    # paper's sine) while the friction level drifts up 3.6 % over the hour (~40 s on one core)
    h, n = 2.5e-3, 1_440_000
    m = PZTStageModel(offset_drift_rate=1e-5)
    w = 2 * math.pi * 0.5
    integral, worst, z_max = 0.0, 0.0, 0.0
    for k in range(n):
        t = k * h
        e = 1e-3 * math.sin(w * t) - m.x_meas()
        integral += e * h
        m.u = 2.0e3 * e + 4.0e4 * integral + math.copysign(0.62, math.cos(w * t))
        m.step(h)
        if k % 400 == 0:
            worst = max(worst, abs(e)) if t > 10 else worst
            z_max = max(z_max, abs(m.z))
    assert all(math.isfinite(q) for q in (m.t, m.x, m.v, m.z, m.friction_now()))
    assert m.t == pytest.approx(3600.0, abs=1e-6)
    assert worst < 100e-6  # still tracking after an hour
    assert z_max <= m.p["Fs_neg"] * 1.035 * 1.036 / m.p["sigma0"]
    assert m.stop_events == 0


@pytest.mark.parametrize("name", ["u", "F_ext"])
def test_non_finite_input_is_refused_by_the_model(name):
    m = PZTStageModel()
    setattr(m, name, float("nan"))
    with pytest.raises(ValueError, match=f"input {name} = nan; expected a finite number"):
        m.step(2.5e-3)
    assert m.t == 0.0 and m.x == 0.0  # nothing happened


# -- encoder noise ------------------------------------------------------------------------------------------
def test_splitmix64_gives_the_published_reference_outputs():
    # the reference C code (Vigna, splitmix64.c) and java.util.SplittableRandom: seeds 1234567 and 0
    assert [noise.splitmix64(1234567, j) for j in range(5)] == [
        6457827717110365317, 3203168211198807973, 9817491932198370423, 4593380528125082431, 16408922859458223821]
    assert [noise.splitmix64(0, j) for j in range(3)] == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


def _readings_at_rest(n, **params):
    """(x_meas - x) over n communication points of a slide held at rest (u = 0)."""
    m = PZTStageModel(**params)
    out = []
    for _ in range(n):
        out.append(m.x_meas() - m.x)
        m.step(2.5e-3)
    assert m.x == 0.0  # the noise does not enter the dynamics
    return np.array(out)


def test_encoder_noise_is_gaussian_white_with_the_given_rms():
    n, rms = 20000, 1e-7
    e = _readings_at_rest(n, encoder_resolution=0.0, encoder_noise=rms, noise_seed=11)
    # statistical uncertainty of n independent N(0, rms^2) samples; 4 standard deviations each
    assert abs(e.mean()) <= 4 * rms / math.sqrt(n)
    assert abs(e.std() / rms - 1.0) <= 4 / math.sqrt(2 * n)
    assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) <= 4 / math.sqrt(n)
    kurtosis = np.mean(e ** 4) / e.var() ** 2  # 3 for a Gaussian; its standard deviation is sqrt(24 / n)
    assert abs(kurtosis - 3.0) <= 4 * math.sqrt(24 / n)


def test_encoder_noise_is_added_before_quantization():
    # the reading of a slide at x = 0 is q round(n / q): its variance is sum_k (k q)^2 P(k), with
    # P(k) = Phi((k + 1/2) q / rms) - Phi((k - 1/2) q / rms) (computed here from the normal distribution)
    n, q, rms = 20000, 1e-7, 1e-7
    e = _readings_at_rest(n, encoder_noise=rms, noise_seed=5)
    np.testing.assert_allclose(e / q, np.round(e / q), atol=1e-6)  # whole counts
    phi = lambda a: 0.5 * (1 + math.erf(a / math.sqrt(2)))  # noqa: E731
    var = sum((k * q) ** 2 * (phi((k + 0.5) * q / rms) - phi((k - 0.5) * q / rms)) for k in range(-12, 13))
    fourth = sum((k * q) ** 4 * (phi((k + 0.5) * q / rms) - phi((k - 0.5) * q / rms)) for k in range(-12, 13))
    sd_var = math.sqrt((fourth - var ** 2) / n)  # standard deviation of the sample variance
    assert abs(np.mean(e ** 2) - var) <= 4 * sd_var
    assert var == pytest.approx(rms ** 2 + q ** 2 / 12, rel=1e-3)  # Sheppard's correction, for scale


def test_encoder_noise_is_reproducible_with_its_seed_and_read_once_per_point():
    a = _readings_at_rest(400, encoder_noise=2e-7, noise_seed=42)
    b = _readings_at_rest(400, encoder_noise=2e-7, noise_seed=42)
    c = _readings_at_rest(400, encoder_noise=2e-7, noise_seed=43)
    assert np.array_equal(a, b)
    assert np.count_nonzero(a != c) > 300
    m = PZTStageModel(encoder_noise=2e-7, noise_seed=42)
    m.step(2.5e-3)
    assert m.x_meas() == m.x_meas() == a[1]  # reading twice gives the same point
    m.step(0.0)  # no time passes: no new point
    assert m.x_meas() == a[1]


def test_encoder_noise_off_by_default_leaves_the_reading_as_it_was():
    m = PZTStageModel()
    assert m.p["encoder_noise"] == 0.0 and m.noise == 0.0
    for k in range(400):
        m.u = stick_slip_command(k * 2.5e-3 + 0.4)
        m.step(2.5e-3)
        assert m.x_meas() == 1e-7 * round(m.x / 1e-7)
    assert m.noise_index == 0  # the stream is never consulted


def test_get_set_state_restores_the_noise_stream_exactly():
    def run(model, k0, k1):
        out = []
        for k in range(k0, k1):
            model.u = stick_slip_command(k * 2.5e-3 + 0.4)
            model.step(2.5e-3)
            out.append((model.x, model.x_meas()))
        return out

    params = dict(encoder_noise=1.5e-7, noise_seed=2024)
    m = PZTStageModel(**params)
    run(m, 0, 300)
    saved = m.get_state()
    first = run(m, 300, 700)
    fresh = PZTStageModel(**params)
    fresh.set_state(saved)
    assert run(fresh, 300, 700) == first
    assert sum(xm != 1e-7 * round(x / 1e-7) for x, xm in first) > 200  # the readings are noisy
