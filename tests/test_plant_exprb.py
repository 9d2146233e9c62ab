"""The plant's exponential Rosenbrock integrator (plant_src/pztstage_model/exprb.py, ``integrator = 1`` and 2):
its phi functions against scipy's expm, its continuous extension against its own step, its generated loop against
the same loop calling the tested closure ``_fast_rhs``, and the auto mode's choice.  Its accuracy against Radau, the stops and the state replay are tests/test_plant_model.py's, run for
every integrator; the LuGre benchmark runs on the default."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from pztstage_model import exprb, inline
from pztstage_model.model import PZTStageModel

from test_plant_inline import CALLING, CASES
from test_plant_model import RHS_CASES, reference_rhs, rhs_case, stick_slip_command


@pytest.mark.parametrize("case", list(RHS_CASES), ids=list(RHS_CASES))
def test_f_and_jacobian_match_the_independent_rhs_and_its_jacobian(case):
    p, m, u, F_ext = rhs_case(case)
    f, jac = reference_rhs(p, u, F_ext)
    rng = np.random.default_rng(11)
    for _ in range(300):
        t, x = rng.uniform(0, 50), rng.uniform(-0.04, 0.04)
        v = rng.choice([1, -1]) * 10 ** rng.uniform(-7, math.log10(0.3))  # up to past v_max = 0.25
        z = rng.uniform(-1, 1) * p["Fs_neg"] / p["sigma0"]
        fv, fz, bvv, bvz, bzv, bzz, qv, qz = exprb.f_and_jacobian(m._rhs_constants(1 if v > 0 else -1), t, x, v, z)
        J = np.array(jac(t, (x, v, z)))
        e = 0.1  # the time derivative (the drift) by a central difference: truncation and round-off ~1e-7
        ft = (np.array(f(t + e, (x, v, z))) - np.array(f(t - e, (x, v, z)))) / (2 * e)
        np.testing.assert_allclose([fv, fz], f(t, (x, v, z))[1:], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose([bvv, bvz, bzv, bzz], [J[1][1], J[1][2], J[2][1], J[2][2]], rtol=1e-10,
                                   atol=1e-9 * np.abs(J).max())
        q_ref = [J[1][0] * v + ft[1], J[2][0] * v + ft[2]]
        np.testing.assert_allclose([qv, qz], q_ref, rtol=1e-5, atol=1e-5 * (np.abs(q_ref).max() + 1e-12))


def phi_reference(A, k_max=5):
    """phi_1..phi_kmax of the 2x2 matrix A from expm of the block matrix [[A, I, 0..], [0, 0, I, ..], ..]."""
    n = 2 * (k_max + 1)
    M = np.zeros((n, n))
    M[:2, :2] = A
    for j in range(k_max):
        M[2 * j:2 * j + 2, 2 * j + 2:2 * j + 4] = np.eye(2)
    E = expm(M)
    return [expm(A)] + [E[:2, 2 * k:2 * k + 2] for k in range(1, k_max + 1)]


# hh B for the x preset's Jacobian blocks: stuck (a ringing pair), sliding (real, one eigenvalue stiff), both
# tiny (a short substep), nearly equal eigenvalues on either side (the interpolated case), and a Stribeck
# branch with a positive eigenvalue
MATRICES = {
    "stuck 2.5 ms": [[-2.3, -3466.0], [0.0025, -0.02]],
    "sliding 2.5 ms": [[-0.2, -3500.0], [0.00009, -16.0]],
    "short substep": [[-1e-4, -0.3], [1e-7, -1e-5]],
    "nearly confluent, complex": [[-1.0, -1.0], [1e-7 + 4e-8, -1.0 - 2e-4]],
    "nearly confluent, real": [[-1.0, 1.0], [1e-8, -1.0]],
    "confluent": [[-0.7, 0.0], [0.0, -0.7]],
    "positive eigenvalue": [[0.8, -2.0], [0.3, -0.5]],
}


@pytest.mark.parametrize("name", list(MATRICES), ids=list(MATRICES))
def test_phi_functions_of_the_2x2_block_match_expm(name):
    A = np.array(MATRICES[name])
    mu = 0.5 * (A[0, 0] + A[1, 1])
    N = A - mu * np.eye(2)
    dd = N[0, 0] ** 2 + N[0, 1] * N[1, 0]
    cs = exprb._phis(mu, dd)
    for k, ref in enumerate(phi_reference(A)):
        got = cs[k] * np.eye(2) + cs[6 + k] * N
        # 1e-11 of the entries' scale, two orders below the integrator's rtol: near equal eigenvalues, c and s
        # are interpolated in dd (error ~ e^4 times their dd-derivatives, exprb._CONFLUENT), just outside the
        # divided differences lose eps / e ~ 5e-13; measured at most 2e-12 (phi_5, which only enters x's part)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * np.abs(ref).max(), err_msg=f"phi_{k}")


def _steps_with_events(integrator=1, n=1200):
    """(step tuples, end states) of every exprb43 substep that _land looked at in a stick-slip run."""
    seen = []
    land = exprb._land

    def spy(self, step, xn, vn, d):
        seen.append((step, xn, vn))
        return land(self, step, xn, vn, d)

    m = PZTStageModel(integrator=integrator)
    exprb._land = spy
    try:
        for k in range(n):
            m.u = stick_slip_command((k // 4) * 0.01)  # held for 10 ms: the stuck mode rings and reverses
            m.step(2.5e-3)
    finally:
        exprb._land = land
    return seen


def test_continuous_extension_starts_and_ends_on_the_step_and_its_slope_is_dv():
    seen = _steps_with_events()
    assert len(seen) > 20  # the run reverses, in the stuck phase and after slides
    for step, xn, vn in seen[::max(1, len(seen) // 20)]:
        t, x, v, z = step[:4]
        x0, v0, z0, _ = exprb.dense(step, 0.0)
        assert (x0, v0, z0) == (x, v, z)
        x1, v1, _, _ = exprb.dense(step, 1.0)
        assert x1 == pytest.approx(xn, rel=1e-15, abs=1e-18) and v1 == pytest.approx(vn, rel=1e-12, abs=1e-18)
        for th in (0.2, 0.5, 0.8):
            e = 1e-6
            fd = (exprb.dense(step, th + e)[1] - exprb.dense(step, th - e)[1]) / (2 * e)
            assert exprb.dense(step, th)[3] == pytest.approx(fd, rel=1e-6, abs=1e-9 * abs(vn - v) + 1e-20)


def test_auto_gives_the_dormand_prince_floats_where_no_segment_is_stiff():
    # the paper's 1 mm, 0.5 Hz sine under a PI loop: at most ~3 mm/s, sigma0 |v| dt / Fc < 2.5 < STIFF
    runs = []
    for integrator in (0, 2):
        m = PZTStageModel(integrator=integrator)
        integral, trace = 0.0, []
        for k in range(1600):
            e = 1e-3 * math.sin(math.pi * k * 2.5e-3) - m.x_meas()
            integral += e * 2.5e-3
            m.u = 2.0e3 * e + 4.0e4 * integral + math.copysign(0.62, math.cos(math.pi * k * 2.5e-3))
            m.step(2.5e-3)
            trace.append((m.x, m.v, m.z, m.n_substeps))
        runs.append(trace)
    assert runs[0] == runs[1]
    assert max(abs(v) for _, v, _, _ in runs[0]) > 1e-3


def test_auto_takes_exprb43_on_a_fast_slide_only():
    m = PZTStageModel(integrator=2)
    m.u = 1.0  # slides at ~30 mm/s: sigma0 |v| dt / Fc ~ 25
    for _ in range(40):
        m.step(2.5e-3)
    n0 = m.n_evaluations
    m.step(2.5e-3)
    assert exprb.stiff(m, m.t + 2.5e-3) and m.n_evaluations > n0
    m.u, m.v = 0.0, 1e-4
    assert not exprb.stiff(m, m.t + 2.5e-3)


CALLING_INTEGRATE = inline.compile_loop(dict(vars(exprb)), body=CALLING, loop=exprb.LOOP)


@pytest.mark.parametrize("integrator", (1, 2))
@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_the_generated_stages_give_the_calling_loop_s_floats(case, integrator, monkeypatch):
    """exprb43's stages are inline.RHS_BODY written out (exprb.LOOP): the same states, bit for bit, at every step,
    as the loop whose stages call ``_fast_rhs`` (in every branch of the right-hand side, reversals and stops)."""
    opts = dict(CASES[case])
    gain = opts.pop("u_", 1.0)
    F_ext = opts.pop("F_ext_", 0.0)
    traces, models = [], []
    for calling in (False, True):
        if calling:
            monkeypatch.setattr(exprb, "integrate", CALLING_INTEGRATE)
        m = PZTStageModel(**dict(opts, integrator=integrator))
        m.F_ext = F_ext
        trace = []
        for k in range(1600):  # 4 s at 400 Hz: sticks, breaks away, slides and reverses
            m.u = gain * stick_slip_command(k * 0.0025)
            m.step(0.0025)
            trace.append((m.t, m.x, m.v, m.z, m.n_substeps, m.n_evaluations, m.at_stop, m.h_next))
        traces.append(trace)
        models.append(m)
    assert traces[0] == traces[1]
    assert models[0].n_evaluations > 1000 and max(abs(s[2]) for s in traces[0]) > 1e-3  # exprb43 ran, it slid
    if case == "stops":
        assert models[0].stop_events > 0
