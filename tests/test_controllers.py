"""The plain control laws (pztctl): Lyapunov solution, error dynamics, learning, eq (8), the LuGre
observer against the plant, parameter checks, the sampled API, and one closed loop on the master's plain
back end."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

from fmu_common import paper
from pztctl.base import ControllerParameterError
from pztctl.fat import (N_BASIS, PAPER_PRESET, FATFeedback, FATLaw, direction, directional_basis, fourier_basis,
                        lyapunov_P, velocity_terms)
from pztctl.observer import LUGRE, SATURATED, STICK, LuGreObserver, karnopp
from pztctl.pid import PIDLaw
from pztctl.trajectory import CubicTrajectory
from pztctl.velocity import VelocityFilter
from pztstage_model.model import PZTStageModel
from pztstage_model.presets import PRESETS

ROOT = Path(__file__).resolve().parents[1]
OBSERVER_NAMES = ("sigma0", "sigma1", "Fc_pos", "Fs_pos", "vs_pos", "sigma2_pos",
                  "Fc_neg", "Fs_neg", "vs_neg", "sigma2_neg")


# --- helpers ------------------------------------------------------------------------------------------
def mass_loop(law, h, n, force, m=0.1425, c=0.0, x_ref=0.0, x0=0.0):
    """Exact ZOH loop of law on m x'' = u_force - c v + force(t) (no friction); returns t, e arrays."""
    A = np.array([[0.0, 1.0], [0.0, -c / m]])
    B = np.array([[0.0], [1.0 / m]])
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), h)
    bd = Bd.ravel()
    x = np.array([x0, 0.0])
    law.reset(0.0)
    ts, es = np.empty(n), np.empty(n)
    for k in range(n):
        t = k * h
        u = law.compute(t, float(x[0]), x_ref, 0.0, 0.0)
        ts[k], es[k] = t, x_ref - x[0]
        x = Ad @ x + bd * (law.p["Kc"] * u + force(t + 0.5 * h))
        law.advance(h)
    return ts, es


# --- Lyapunov, error dynamics, learning -------------------------------------------------------------------
@pytest.mark.parametrize("m, k0, k1, Q", [
    (0.1425, 8e3, 4.0, (2e6, 0.0, 0.0)),
    (0.40, 8e3, 4.0, (1.0, 0.3, 2.0)),
    (1.0, 1.0, 0.5, (3.0, -1.0, 1.0)),
])
def test_lyapunov_solution(m, k0, k1, Q):
    """The closed form (no scipy in the FMUs) against the equation and against scipy's solver."""
    from scipy.linalg import solve_continuous_lyapunov

    P = np.array(lyapunov_P(m, k0, k1, *Q))
    A = np.array([[0.0, 1.0], [-k0 / m, -k1 / m]])
    Qm = np.array([[Q[0], Q[1]], [Q[1], Q[2]]])
    residual = A.T @ P + P @ A + Qm
    scale = np.abs(A.T @ P).max() + np.abs(Qm).max()
    assert np.abs(residual).max() <= 1e-12 * scale
    assert np.allclose(P, P.T, rtol=0.0, atol=1e-14 * np.abs(P).max())
    assert np.all(np.linalg.eigvalsh(P) > 0.0)
    # the closed form of the entries that the update law uses: P12 = Q11/(2 a0), P22 = (Q11/a0 + Q22)/(2 a1)
    a0, a1 = k0 / m, k1 / m
    assert P[0, 1] == pytest.approx(Q[0] / (2 * a0), rel=1e-12)
    assert P[1, 1] == pytest.approx((Q[0] / a0 + Q[2]) / (2 * a1), rel=1e-12)
    # scipy solves a X + X a^H = q: with a = A' that is A'P + PA = -Q
    Ps = solve_continuous_lyapunov(A.T, -Qm)
    assert np.allclose(P, Ps, rtol=1e-9, atol=1e-12 * np.abs(Ps).max())  # scipy is the less exact of the two


def test_perfect_model_error_dynamics_match_the_analytic_solution():
    """f = 0 (a pure mass, no friction, no adaptation): e'' + (k1/m) e' + (k0/m) e = 0."""
    m, k0, k1 = 0.1425, 8e3, 4.0
    h = 1e-5  # fine sampling: the sampled loop approaches the continuous one
    law = FATLaw(m=m, k0=k0, k1=k1, friction_model=0, Qf_inv=0.0, f_v=5e3, f_vd=0.0)  # one 5 kHz estimate
    e0 = 10e-6
    t, e = mass_loop(law, h, int(0.1 / h), lambda t: 0.0, m=m, x_ref=e0)
    zeta_w = k1 / (2 * m)
    wd = math.sqrt(k0 / m - zeta_w ** 2)
    analytic = e0 * np.exp(-zeta_w * t) * (np.cos(wd * t) + zeta_w / wd * np.sin(wd * t))
    assert np.abs(e - analytic).max() <= 0.02 * e0
    # and it is that equation, not a neighbour: the error with k1 doubled is far off
    wrong = e0 * np.exp(-2 * zeta_w * t) * np.cos(math.sqrt(k0 / m - 4 * zeta_w ** 2) * t)
    assert np.abs(e - wrong).max() >= 0.2 * e0


def _learning_run(Qf_inv, sigma_f, seconds=30.0):
    """400 Hz loop on a damped mass (c = 16 N s/m, like the x stage) with f(t) = 0.05 + 0.03 sin(2 pi t / T)
    N, T = T_basis: f is in the span of the basis.  Returns (max |e| over the last period, law)."""
    T = 2.0
    f = lambda t: 0.05 + 0.03 * math.sin(2 * math.pi * t / T)  # noqa: E731
    law = FATLaw(friction_model=0, Qf_inv=Qf_inv, sigma_f=sigma_f, T_basis=T, Q11=1e7, basis=0)
    h = paper.SAMPLE_TIME
    t, e = mass_loop(law, h, int(seconds / h), f, c=16.0)
    return float(np.abs(e[t >= seconds - T]).max()), law


def test_fat_learns_a_lumped_error_down_to_the_sigma_bound():
    """A constant plus a sinusoid: with adaptation the error shrinks to a bound that the
    sigma-modification sets (proportional to sigma_f); without adaptation it stays max f / k0."""
    no_adapt, _ = _learning_run(0.0, 0.1)
    adapt, law = _learning_run(10.0, 0.1)
    adapt_01, _ = _learning_run(10.0, 0.01)
    adapt_001, law_001 = _learning_run(10.0, 0.001)
    assert no_adapt == pytest.approx(0.08 / 8e3, rel=0.02)  # max f / k0
    # sigma-mod equilibrium sigma W = Qf_inv <Z s>: e ~ sigma max|f| / (Qf_inv c1), c1 = Kc P12 / m = Q11 / (2 k0)
    c1 = 1e7 / (2 * 8e3)
    bound = 0.1 * 0.08 / (10.0 * c1)
    assert 0.5 * bound <= adapt <= 1.5 * bound
    assert adapt <= 0.2 * no_adapt
    assert adapt_01 == pytest.approx(0.1 * adapt, rel=0.3)  # the bound scales with sigma_f
    assert adapt_001 <= 0.02 * adapt
    # and the weights converge to the disturbance's Fourier coefficients (constant, sin(w t))
    assert law_001.W[0] == pytest.approx(0.05, rel=0.01)
    assert law_001.W[1] == pytest.approx(0.03, rel=0.01)
    assert max(abs(w) for w in law_001.W[2:]) <= 1e-3
    assert 0.6 * 0.05 < law.W[0] < 0.95 * 0.05  # sigma = 0.1 leaks a part of it


def test_fourier_basis():
    w = 2 * math.pi / 3.0
    for t in (0.0, 0.37, 2.9, 123.4):
        Z = fourier_basis(t, w)
        ref = [1.0] + [f(k * w * t) for k in range(1, 9) for f in (math.sin, math.cos)]
        assert len(Z) == N_BASIS == 17
        assert np.allclose(Z, ref, rtol=0.0, atol=1e-12)


# --- the directional basis (basis = 1) and the paper's preset (basis = 0) -----------------------------------
def test_direction_follows_the_planned_motion_and_is_held():
    v_dir = 2e-4
    assert direction(0.0, 0.0, v_dir) == 0.0  # before the first move: no direction
    assert direction(1e-4, 0.0, v_dir) == 0.0  # starting, still below the threshold
    assert direction(3e-4, 0.0, v_dir) == 1.0
    assert direction(0.0, 1.0, v_dir) == 1.0  # dwell: held
    assert direction(-1e-4, 1.0, v_dir) == 1.0  # reversing, below the threshold: held
    assert direction(-3e-4, 1.0, v_dir) == -1.0
    Z = directional_basis(1.3, 2 * math.pi / 10.0, -1.0, 3.0)
    assert len(Z) == N_BASIS + 1 and Z[:N_BASIS] == fourier_basis(1.3, 2 * math.pi / 10.0) and Z[-1] == -3.0


def _direction_run(law, moves=8, F0=0.05, c=16.0):
    """400 Hz exact-ZOH loop on a damped mass with a force F0 d(t) that flips with the direction of the
    reference (a Coulomb error); the reference moves 0 -> 1 mm -> 0 -> ... at 2 mm/s with 0.25 s dwells.
    The damping c (the sampled loop needs it, docs/controllers.md) acts on the tracking error only: the plant
    also gets c v_ref, so the lumped error f is F0 d.  Returns (max |e| per move, law)."""
    m, h = law.p["m"], paper.SAMPLE_TIME
    traj = CubicTrajectory([0.0] + [1e-3, 0.0] * (moves // 2), 2e-3, 0.25)
    Ad, Bd, *_ = cont2discrete((np.array([[0.0, 1.0], [0.0, -c / m]]), np.array([[0.0], [1.0 / m]]), np.eye(2),
                                np.zeros((2, 1))), h)
    bd = Bd.ravel()
    x = np.zeros(2)
    law.reset(0.0)
    d = 0.0
    peaks = [0.0] * moves
    for k in range(int(round(traj.duration / h))):
        t = k * h
        xr, vr, ar = traj(t)
        u = law.compute(t, float(x[0]), xr, vr, ar)
        d = direction(vr, d, law.p["v_dir"])  # the same d as the law's: f is exactly in the span
        for i, (ts, T, _, _) in enumerate(traj.segments):
            if ts <= t < ts + T:
                peaks[i] = max(peaks[i], abs(xr - x[0]))
        x = Ad @ x + bd * (law.p["Kc"] * u + F0 * d + c * vr)
        law.advance(h)
    return peaks, law


# the 18-term directional basis as it was the default (basis 1, Table 1's Qf_inv, the update's raw v_ref - v_hat,
# the shared velocity estimate in the damping term)
DIRECTIONAL = {"basis": 1, "c_d": 3.0, "Qf_inv": 10.0, "de_filtered": 0, "f_vd": 0.0}  # fb5dd79's directional FAT


def test_directional_basis_learns_a_force_that_flips_with_the_direction():
    """f = F0 d(t) is in the span of the directional basis (its last term c_d d): the weight converges to
    F0 / c_d, up to the sigma-modification's leak, and the error falls from move to move.  The paper's
    time-only basis cannot represent it (a Fourier series in t with T_basis = 100 s cannot flip sign every
    0.75 s): its error does not fall, and the sign it learned in one move is wrong in the next."""
    F0 = 0.05
    new, law = _direction_run(FATLaw(friction_model=0, sigma_f=0.001, **DIRECTIONAL))
    # the paper's law without friction compensation: its eq (8) stuck step and stuck test have nothing to act on
    eq8 = ("stick_gain", "stuck_velocity", "breakaway_release", "hold_release")
    old, _ = _direction_run(FATLaw(friction_model=0, **{k: v for k, v in PAPER_PRESET.items() if k not in eq8}))
    still, _ = _direction_run(FATLaw(friction_model=0, Qf_inv=0.0))
    assert old[0] == pytest.approx(new[0], rel=0.05)  # move 1: nothing learned yet
    assert still[-1] == pytest.approx(still[1], rel=1e-3)  # without adaptation every reversal costs the same
    assert new[-1] <= 0.25 * new[0] and new[-1] <= 0.2 * still[-1]
    assert old[-1] >= old[0]  # the paper's basis carries the last move's sign into the next: worse, not better
    # the known answer: c_d W -> F0 (f_hat -> F0 d; the rest of the loop's error biases it by < 20 %),
    # with nothing of it left in the time terms
    assert law.W[-1] * law.p["c_d"] == pytest.approx(F0, rel=0.2)
    assert max(abs(w) for w in law.W[:N_BASIS]) <= 0.01 * F0
    # the sigma floor: with sigma_f = 0.1 (Table 1's) the weight leaks towards zero between corrections
    _, leaky = _direction_run(FATLaw(friction_model=0, sigma_f=0.1, **DIRECTIONAL))
    assert 0.5 * F0 < leaky.W[-1] * leaky.p["c_d"] < law.W[-1] * law.p["c_d"]


def test_direction_basis_learns_the_direction_term_and_carries_it_to_the_other_direction():
    """basis = 2 (the default), Z = [1, c_d d]: f = F0 d(t) is in its span, so the error falls from move to move;
    and because the gradient step is along Z, what one move teaches goes (c_d^2 - 1) / (c_d^2 + 1) into the
    other direction with the opposite sign (docs/controllers.md, "The direction basis"): one update step at
    d = +1 predicts -0.8 of its f_hat change for d = -1 at c_d = 3, 0 at c_d = 1, -0.6 at c_d = 2."""
    h, e = paper.SAMPLE_TIME, 1e-6
    for c_d, rho in ((3.0, 0.8), (1.0, 0.0), (2.0, 0.6)):
        law = FATLaw(friction_model=0, basis=2, c_d=c_d, sigma_f=0.0)
        law.reset(0.0)
        law.compute(0.0, 0.0, e, 5e-3, 0.0)  # moving forward (d = +1), 1 um behind
        assert law.feedback.Z == [1.0, c_d]
        law.advance(h)
        plus, minus = law.W[0] + c_d * law.W[1], law.W[0] - c_d * law.W[1]
        assert plus < 0.0 and minus == pytest.approx(-rho * plus, rel=1e-12, abs=1e-18)
    F0 = 0.05
    new, law = _direction_run(FATLaw(friction_model=0, basis=2, sigma_f=0.001, de_filtered=1))
    still, _ = _direction_run(FATLaw(friction_model=0, basis=2, Qf_inv=0.0))
    assert len(law.W) == 2
    assert new[-1] <= 0.1 * new[0] and new[-1] <= 0.1 * still[-1]
    # the weights: the direction term holds F0 / c_d, the common mode next to nothing (f has none)
    assert law.W[1] == pytest.approx(F0 / law.p["c_d"], rel=0.05) and abs(law.W[0]) <= 0.05 * F0
    # with the update's velocity error v_ref - v_hat (de_filtered = 0) the filter's lag under acceleration
    # (14.8 ms x a_ref) is learned as well: f_hat overshoots F0 and the moves keep 2-3 um
    lagged, law0 = _direction_run(FATLaw(friction_model=0, basis=2, sigma_f=0.001, de_filtered=0))
    assert law0.W[0] + law0.p["c_d"] * law0.W[1] >= 1.1 * F0 and min(lagged[4:]) >= 2.0 * max(new[4:])


def test_directional_state_replays_across_a_reversal():
    """get_state/set_state keep W, d and the pending sample's direction: a replay from a state taken
    between compute() and advance(), at a reversal, is bit-identical (the FMU's get/set FMU state)."""
    law = FATLaw()
    law.reset(0.0)
    h = 0.0025
    vr = [2e-3 * math.sin(2 * math.pi * 0.5 * k * h) for k in range(600)]
    xr = np.cumsum(vr) * h
    inputs = [(k * h, 1e-7 * round(0.98 * xr[k] / 1e-7), float(xr[k]), vr[k], 0.0) for k in range(600)]
    flip = next(k for k in range(300, 600) if vr[k] < -2e-4)  # d flips here
    for inp in inputs[:flip]:
        law.compute(*inp)
        law.advance(h)
    assert law.d == 1.0
    law.compute(*inputs[flip])  # pending: the direction of this sample is -1, d is still +1
    saved = json.loads(json.dumps(law.get_state()))
    assert saved["law"]["d"] == 1.0 and saved["law"]["d_k"] == -1.0
    first = []
    law.advance(h)
    for inp in inputs[flip + 1:]:
        first.append((law.compute(*inp), law.f_hat))
        law.advance(h)
    replay = FATLaw()
    replay.set_state(saved)
    replay.advance(h)
    second = []
    for inp in inputs[flip + 1:]:
        second.append((replay.compute(*inp), replay.f_hat))
        replay.advance(h)
    assert first == second
    assert replay.d == -1.0


def test_directional_basis_takes_no_gradient_step_in_the_stuck_branch():
    """Eq (8)'s stuck branch replaces F_hat - f_hat (f_hat is not in the command, (10) is not the applied
    law): the directional basis' weights then only decay by exp(-sigma_f h); moving (LuGre branch) they take
    the gradient step.  The paper's basis keeps Table 1's update in every branch."""
    h = 0.0025
    for basis, frozen in ((1, True), (0, False)):
        law = FATLaw(basis=basis)
        law.reset(0.0)
        law.W = [0.01] * len(law.W)
        law.d = 1.0
        law.compute(0.0, 0.0, 1e-6, 0.0, 0.0)  # at rest, 1 um of error: stuck
        assert law.branch == STICK
        before = list(law.W)
        law.advance(h)
        decayed = [w * math.exp(-law.p["sigma_f"] * h) for w in before]
        assert (law.W == decayed) == frozen
        law.compute(h, 0.0, 1e-6, 5e-3, 0.0)  # the reference moving: LuGre, the gradient step
        assert law.branch == LUGRE
        before = list(law.W)
        law.advance(h)
        assert law.W != [w * math.exp(-law.p["sigma_f"] * h) for w in before]


def _per_move_peaks(run):
    """max |e| (encoder) within each move of a run (pztsim.RunData: summary.json's "moves")."""
    return [m["max_abs_error_m"] for m in run.metrics["moves"]]


def test_paper_preset_is_todays_law(monkeypatch):
    """basis = 0 with the old defaults (PAPER_PRESET) is the law of Table 1 as it was: the committed x cubic
    5 mm/s run gives the same encoder errors with the closed-form P as with scipy's Lyapunov solution (they
    differ in the last bits only), and the law has today's 17 weights."""
    import pztsim

    scn = pztsim.load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").only("fat").with_overrides(
        controllers={"fat": PAPER_PRESET})
    closed = pztsim.run(scn, backend="plain").runs["fat"].metrics
    original = FATFeedback.__init__

    def scipy_bind(self, p, t0):
        from scipy.linalg import solve_continuous_lyapunov

        original(self, p, t0)
        A = np.array([[0.0, 1.0], [-p["k0"] / p["m"], -p["k1"] / p["m"]]])
        P = solve_continuous_lyapunov(A.T, -np.array([[p["Q11"], p["Q12"]], [p["Q12"], p["Q22"]]]))
        self.bP = [p["Kc"] / p["m"] * float(P[1, 0]), p["Kc"] / p["m"] * float(P[1, 1])]

    monkeypatch.setattr(FATFeedback, "__init__", scipy_bind)
    todays = pztsim.run(scn, backend="plain").runs["fat"].metrics
    for key in ("max_moving_error_m", "steady_state_error_m", "max_abs_error_m"):
        assert closed[key] == pytest.approx(todays[key], abs=1e-7), key  # one encoder count
    law = FATLaw(**PAPER_PRESET)
    law.reset(0.0)
    assert len(law.W) == N_BASIS == 17


def test_directional_basis_learns_on_the_mismatched_plant():
    """Plant Coulomb/static friction 15 % above the controller's model, 6 moves 0 -> 5 mm -> 0 at 5 mm/s
    (the master's plain back end): the directional FAT's error falls from move 1 to move 6; the paper's
    grows (issue #10)."""
    import pztsim

    base = pztsim.load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").only("fat")
    over = {k: base.plant[k] * 1.15 for k in ("Fc_pos", "Fs_pos", "Fc_neg", "Fs_neg")}
    scn = base.with_overrides(plant=over, trajectory={"waypoints": [0.0] + [5e-3, 0.0] * 3})
    peaks = {}
    for name, params in (("new", {}), ("paper", PAPER_PRESET)):
        run = pztsim.run(scn.with_overrides(controllers={"fat": params}), backend="plain").runs["fat"]
        peaks[name] = _per_move_peaks(run)
    new, old = peaks["new"], peaks["paper"]
    assert new[-1] <= 0.6 * new[0] and new[-1] <= 7e-6
    assert old[-1] > old[0]


# --- eq (8), observer --------------------------------------------------------------------------------------
@pytest.mark.parametrize("v, e, u_act, branch, value", [
    (0.0, 1e-6, 0.3, STICK, 0.3),          # stuck, error beyond phi, below f_max: the applied force
    (0.0, -1e-6, -0.3, STICK, -0.3),
    (1e-5, 1e-6, 0.9, SATURATED, 0.7),     # stuck, |u| >= f_max: f_max sgn(u)
    (-1e-5, -1e-6, -0.9, SATURATED, -0.7),
    (1e-5, 1e-8, 0.3, LUGRE, 0.55),        # |e| < phi: LuGre
    (1e-3, 1e-6, 0.3, LUGRE, 0.55),        # moving (|v| >= delta): LuGre
    (-1e-3, 1e-6, 0.9, LUGRE, 0.55),
])
def test_karnopp_branches(v, e, u_act, branch, value):
    F, b = karnopp(0.55, u_act, v, e, delta=8e-5, phi=5e-8, f_max=0.7)
    assert b == branch
    assert F == pytest.approx(value, rel=1e-12)


def test_karnopp_branches_in_the_law():
    """Inside PIDLaw: at rest with an error the estimate is the applied force; moving it is LuGre (eq (8) as
    published: stick_gain = 0)."""
    law = PIDLaw(friction_model=2, stick_gain=0.0)
    law.reset(0.0)
    law.compute(0.0, 0.0, 0.0, 0.0, 0.0)
    law.advance(0.0025)
    u = law.compute(0.0025, 0.0, 1e-6, 0.0, 0.0)  # stuck, |e| = 1 um > phi; applied force 0 -> F_hat = 0
    assert law.branch == STICK and law.F_hat == 0.0 and u == pytest.approx(1e4 * 1e-6, rel=1e-9)
    law.advance(0.0025)
    law.compute(0.005, 0.0, 1e-6, 0.0, 0.0)  # still stuck: F_hat = the force applied over the last step
    assert law.branch == STICK and law.F_hat == pytest.approx(u, rel=1e-12)
    for k in range(3, 40):  # a moving slide: LuGre
        law.advance(0.0025)
        law.compute(k * 0.0025, k * 2.5e-6, k * 2.5e-6, 1e-3, 0.0)
    assert law.branch == LUGRE and law.v_hat > 8e-5


@pytest.mark.parametrize("F, dx", [(0.6, 2e-6), (0.6, -3e-6), (-0.5, 1e-6), (0.0, -8e-6), (0.7, 1e-7), (0.2, 4e-5)])
def test_presliding_force_is_the_bristle_equation_at_rest(F, dx):
    """observer.presliding_force is the closed-form solution of dz/dx = 1 - sgn(dx) sigma0 z / Fs (the bristle
    equation at |v| << vs), checked against scipy's integration of that equation; far beyond the presliding
    range it is the static friction of the direction."""
    from scipy.integrate import solve_ivp

    obs = LuGreObserver({"sigma0": 2.5e5, "sigma1": 0.0, "Fc_pos": 0.6, "Fs_pos": 0.7, "vs_pos": 1e-4,
                         "sigma2_pos": 0.0, "Fc_neg": 0.62, "Fs_neg": 0.77, "vs_neg": 1.8e-4, "sigma2_neg": 0.0})
    Fs = 0.7 if dx > 0 else 0.77
    sol = solve_ivp(lambda x, z: [1.0 - math.copysign(1.0, dx) * 2.5e5 * z[0] / Fs], (0.0, dx), [F / 2.5e5],
                    rtol=1e-12, atol=1e-18)
    assert obs.presliding_force(F, dx) == pytest.approx(2.5e5 * sol.y[0, -1], abs=1e-9)
    assert obs.presliding_force(F, math.copysign(1e-3, dx)) == pytest.approx(math.copysign(Fs, dx), abs=1e-12)
    assert obs.presliding_force(F, 0.0) == F


def _stuck_pid(**params):
    """A PIDLaw at rest holding 0.6 N (the last command), one sample into eq (8)'s stuck branch."""
    law = PIDLaw(friction_model=2, KI=0.0, **params)
    law.reset(0.0)
    law.compute(0.0, 0.0, 0.0, 0.0, 0.0)
    law.advance(0.0025)
    law.u_prev = 0.6  # the applied force static friction balances
    return law


@pytest.mark.parametrize("e", [3e-6, -2e-6, 4e-7])
def test_stuck_step_goes_part_of_the_way_to_the_presliding_force(e):
    """In eq (8)'s stuck branch the command is C + step: stick_gain = 0 gives eq (8) as published (step = the
    law's feedback Kp e); stick_gain = lam > 0 the larger of that and lam (F_pre - C), F_pre the observer's
    presliding force for the displacement e less one encoder count (2 phi); a delayed command (delay_compensation
    = 1) halves the step."""
    C = 0.6
    paper_law = _stuck_pid(stick_gain=0.0)
    u0 = paper_law.compute(0.0025, 0.0, e, 0.0, 0.0)
    assert paper_law.branch == STICK and u0 == pytest.approx(C + 1e4 * e, rel=1e-12)
    law = _stuck_pid(stick_gain=0.25)
    u = law.compute(0.0025, 0.0, e, 0.0, 0.0)
    pre = 0.25 * (law.friction.observer.presliding_force(C, e - math.copysign(1e-7, e)) - C)
    assert law.branch == STICK
    assert u == pytest.approx(C + (pre if abs(pre) > abs(1e4 * e) else 1e4 * e), rel=1e-12)
    if e < 0:  # unloading a slide that holds +0.6 N: the presliding step is far the larger
        assert abs(pre) > 5 * abs(1e4 * e)
    late = _stuck_pid(stick_gain=0.25, delay_compensation=1)  # at rest holding C, as above
    assert late.compute(0.0025, 0.0, e, 0.0, 0.0) - C == pytest.approx(0.5 * (u - C), rel=1e-12)


def test_a_one_count_error_gets_eq_8s_own_step():
    """The encoder's last count (|e| <= 2 phi) is left to eq (8)'s fine integration: no chatter on it."""
    for e in (1e-7, -1e-7):
        law = _stuck_pid(stick_gain=0.25)
        assert law.compute(0.0025, 0.0, e, 0.0, 0.0) == pytest.approx(0.6 + 1e4 * e, rel=1e-12)


def test_stuck_step_hands_over_to_eq_8_beyond_the_models_static_friction():
    """Holding more than the model's static friction (the plant's is higher), F_pre - C points away from the
    reference: the step is eq (8)'s own integration, so the slide is still pushed through."""
    law = _stuck_pid(stick_gain=0.25)
    law.u_prev = 0.75  # above Fs_pos = 0.6812 N
    u = law.compute(0.0025, 0.0, 1e-6, 0.0, 0.0)
    assert law.branch == STICK and u == pytest.approx(0.75 + 1e4 * 1e-6, rel=1e-12)


def test_stick_gain_is_checked():
    with pytest.raises(ControllerParameterError, match="stick_gain"):
        PIDLaw(stick_gain=1.5).reset(0.0)
    with pytest.raises(ControllerParameterError, match="stick_gain"):
        FATLaw(stick_gain=-0.1).reset(0.0)


def _break_away(law, held, x_ref=5e-6, speed=4e-4, n=12, h=0.0025):
    """A slide at rest holding ``held`` N (the last command), 5 um short of a reference at rest: one stuck sample,
    then the encoder shows it moving towards the reference at ``speed``.  The samples' (u, branch, F_hat - f_hat)."""
    law.reset(0.0)
    law.compute(0.0, 0.0, 0.0, 0.0, 0.0)
    law.advance(h)
    law.u_prev = held
    out = []
    for k in range(1, n):
        x = max(0.0, (k - 1) * speed * h)  # at rest for the first stuck sample, then moving
        out.append((law.compute(k * h, x, x_ref, 0.0, 0.0), law.branch, law.F_hat - law.f_hat))
        law.advance(h)
    return out


@pytest.mark.parametrize("Law", [FATLaw, PIDLaw])
def test_breakaway_release_limits_the_held_force_to_the_kinetic_level(Law):
    """breakaway_release = 1: when the slide breaks away from eq (8)'s stuck branch while the reference is at rest,
    the compensation holding more than the kinetic friction of the direction of motion is set to that kinetic
    friction (Fc_pos here), and held there; until the break-away every sample is the same as without it.  The
    release at a hold is off here (it would release the force once the slide passes the reference, 3.9)."""
    off = _break_away(Law(friction_model=2, breakaway_release=0, hold_release=0), 0.68)
    on = _break_away(Law(friction_model=2, breakaway_release=1, hold_release=0), 0.68)
    k = next(i for i, (_, b, _) in enumerate(on) if b == LUGRE)  # the break-away sample
    assert k >= 1 and all(b != LUGRE for _, b, _ in on[:k])
    assert on[:k] == off[:k]
    Fc = Law().p["Fc_pos"]
    assert off[k][2] > Fc + 0.05  # without: the held (break-away) level
    assert on[k][2] == pytest.approx(Fc, abs=1e-12)
    assert on[k][0] < off[k][0] - 0.05
    for u, b, comp in on[k + 1:]:
        if b == LUGRE:  # the observer held at the released force (FAT: v_f = v_ref = 0; PID: v_hat drives it on)
            assert comp <= Fc + 0.02 if Law is PIDLaw else comp == pytest.approx(Fc, abs=0.02)


@pytest.mark.parametrize("held, x_ref, speed", [(-0.3, 5e-6, 4e-4),     # the held force opposes the motion: kept
                                                (0.3, 5e-6, 4e-4),      # below the kinetic level: kept
                                                (0.68, 5e-6, 0.0)])     # no break-away: nothing to release
def test_breakaway_release_keeps_what_it_does_not_release(held, x_ref, speed):
    for Law in (FATLaw, PIDLaw):
        assert (_break_away(Law(friction_model=2, breakaway_release=1), held, x_ref, speed)
                == _break_away(Law(friction_model=2, breakaway_release=0), held, x_ref, speed))


def _slip_past_a_hold(law, slip, a_hold=0.0, h=0.0025, v=2e-3, n_move=200):
    """A move at v that the slide follows to the count, then the reference holding still at its end (v_ref = 0,
    a_ref = ``a_hold``) while the encoder shows the slide going on by ``slip`` per sample: (the total compensation
    F_hat - f_hat, eq (8)'s branch, e) of each held sample."""
    law.reset(0.0)
    out = []
    for k in range(n_move + 12):
        t = k * h
        x_ref, v_ref = (v * t, v) if k < n_move else (v * n_move * h, 0.0)
        x_meas = x_ref if k < n_move else x_ref + slip * (k - n_move + 1)
        law.compute(t, round(x_meas / 1e-7) * 1e-7, x_ref, v_ref, 0.0 if k < n_move else a_hold)
        if k >= n_move:
            out.append((law.F_hat - law.f_hat, law.branch, law.e))
        law.advance(h)
    return out


@pytest.mark.parametrize("Law", [FATLaw, PIDLaw])
def test_hold_release_frees_a_slide_that_passed_a_holding_reference(Law):
    """hold_release = 1 (docs/controllers.md 3.9): the reference holds still after a move and the slide slips on
    past it; at the first LuGre sample with the slide more than phi past, the held sliding-level compensation
    (0.45 N here, pushing it further) is released to 0, and stays near 0 while the slide is past; without it the
    compensation stays at the sliding level.  Until then every sample is the same."""
    on = _slip_past_a_hold(Law(friction_model=2, hold_release=1), 1e-6)
    off = _slip_past_a_hold(Law(friction_model=2, hold_release=0), 1e-6)
    k = next(i for i, (_, b, e) in enumerate(on) if b == LUGRE and e < -0.05e-6)
    assert on[:k] == off[:k]
    assert on[k][0] == pytest.approx(0.0, abs=1e-12) and off[k][0] > 0.4
    assert all(abs(c) < 0.02 for c, _, _ in on[k:]) and all(c > 0.4 for c, _, _ in off[k:])


@pytest.mark.parametrize("slip, a_hold", [(-1e-6, 0.0),    # the slide comes back towards the reference: kept
                                          (1e-6, 1e-3)])   # v_ref = 0 but a_ref != 0 (a move's first sample): no hold
def test_hold_release_keeps_what_it_does_not_release(slip, a_hold):
    for Law in (FATLaw, PIDLaw):
        assert (_slip_past_a_hold(Law(friction_model=2, hold_release=1), slip, a_hold)
                == _slip_past_a_hold(Law(friction_model=2, hold_release=0), slip, a_hold))


def test_breakaway_release_needs_the_reference_at_rest():
    """A reference that is still moving keeps the LuGre estimate: no release, the same samples."""
    def moving(law, h=0.0025):
        law.reset(0.0)
        out = []
        for k in range(40):
            t = k * h
            x_meas = 0.0 if k < 10 else (k - 10) * 1e-6  # sticks, then moves
            out.append(law.compute(t, x_meas, 2e-4 * t, 2e-4, 0.0))
            law.advance(h)
        return out
    assert moving(FATLaw(breakaway_release=1)) == moving(FATLaw(breakaway_release=0))


def test_breakaway_release_state_survives_a_json_round_trip():
    """The armed state (a stuck branch at rest) is part of get_state: a replay from the state taken after the
    stuck sample releases at the same sample with the same command."""
    h = 0.0025
    law = FATLaw(breakaway_release=1)
    law.reset(0.0)
    law.compute(0.0, 0.0, 0.0, 0.0, 0.0)
    law.advance(h)
    law.u_prev = 0.68
    law.compute(h, 0.0, 5e-6, 0.0, 0.0)
    assert law.branch == STICK
    law.advance(h)
    saved = json.loads(json.dumps(law.get_state()))
    assert saved["friction"]["stuck_at_rest"] is True
    replay = FATLaw(breakaway_release=1)
    replay.set_state(saved)
    released = False
    for k in range(2, 12):
        x = (k - 1) * 1e-6
        assert replay.compute(k * h, x, 5e-6, 0.0, 0.0) == law.compute(k * h, x, 5e-6, 0.0, 0.0)
        released |= law.branch == LUGRE and law.F_hat - law.f_hat == pytest.approx(law.p["Fc_pos"], abs=1e-12)
        replay.advance(h)
        law.advance(h)
    assert released


def test_breakaway_release_is_a_switch():
    with pytest.raises(ControllerParameterError, match="breakaway_release"):
        FATLaw(breakaway_release=2).reset(0.0)
    # on by default with the lag-matched stuck test (docs/controllers.md 3.5, 3.6); the paper presets keep eq (8)
    assert FATLaw().p["breakaway_release"] == 1 and PIDLaw().p["breakaway_release"] == 1
    assert FATLaw.preset("paper").p["breakaway_release"] == 0 and PIDLaw.preset("paper").p["breakaway_release"] == 0


def test_observer_reproduces_the_plant_friction():
    """Given the plant's true parameters and true velocity, the observer's F equals the plant's
    friction (PZTStageModel, an independent implementation: adaptive RK with its own bristle update)."""
    plant_p = PRESETS["x"] | {"offset_ripple": 0.0, "encoder_resolution": 0.0}
    plant = PZTStageModel(**plant_p)
    plant.reset(0.0)
    true_p = {k: plant_p[k] for k in OBSERVER_NAMES}
    obs = LuGreObserver(true_p)
    soft = LuGreObserver(true_p | {"sigma0": 0.5 * true_p["sigma0"]})  # a wrong model must be seen as wrong
    h = 2e-5
    worst = worst_soft = 0.0
    seen_pos = seen_neg = False
    for k in range(int(0.6 / h)):
        t = k * h
        plant.u = 1.6 * math.sin(2 * math.pi * 2.5 * t)  # slides both ways, sticks at the reversals
        F_plant = plant.friction_now()
        worst = max(worst, abs(obs.force(plant.v)[0] - F_plant))
        worst_soft = max(worst_soft, abs(soft.force(plant.v)[0] - F_plant))
        seen_pos |= plant.v > 1e-3
        seen_neg |= plant.v < -1e-3
        v = plant.v
        plant.step(h)
        v_mean = 0.5 * (v + plant.v)  # the velocity held over the step: the step's mean
        obs.advance(v_mean, h)
        soft.advance(v_mean, h)
    assert seen_pos and seen_neg
    assert worst <= 1e-4  # N, of friction up to 1.3 N
    assert worst_soft >= 0.05


def test_velocity_filter_tracks_a_ramp_and_quantization():
    vf = VelocityFilter(20.0)
    h = 0.0025
    v_true = 3e-3
    for k in range(400):
        y = 1e-7 * round(v_true * k * h / 1e-7)
        vf.estimate(y)
        vf.advance(h)
    _, v = vf.estimate(1e-7 * round(v_true * 400 * h / 1e-7))
    assert v == pytest.approx(v_true, abs=0.02 * v_true)  # type 2: no lag at constant velocity


# --- parameters ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls, name, value, message", [
    (FATLaw, "m", 0.0, r"parameter m: expected > 0"),
    (FATLaw, "m", -0.1, r"parameter m: expected > 0"),
    (FATLaw, "k0", -1.0, r"parameter k0: expected > 0"),
    (FATLaw, "k1", 0.0, r"parameter k1: expected > 0"),
    (FATLaw, "Qf_inv", -10.0, r"parameter Qf_inv: expected >= 0"),
    (FATLaw, "sigma_f", -0.1, r"parameter sigma_f: expected >= 0"),
    (FATLaw, "T_basis", 0.0, r"parameter T_basis: expected > 0"),
    (FATLaw, "Q11", 0.0, r"parameter Q11: expected > 0"),
    (FATLaw, "Q12", 1e9, r"parameter Q12: expected Q positive semi-definite"),
    (FATLaw, "Kc", 0.0, r"parameter Kc: expected > 0"),
    (FATLaw, "friction_model", 3, r"parameter friction_model: expected 0 \(none\), 1"),
    (FATLaw, "friction_velocity", 2, r"parameter friction_velocity: expected 0"),
    (FATLaw, "basis", 3, r"parameter basis: expected 0 \(paper\), 1 \(directional\) or 2 \(direction\)"),
    (FATLaw, "basis", 0.5, r"parameter basis: expected 0 \(paper\), 1"),
    (FATLaw, "c_d", 0.0, r"parameter c_d: expected > 0"),
    (FATLaw, "v_dir", -1e-4, r"parameter v_dir: expected >= 0"),
    (FATLaw, "c_v", -1.0, r"parameter c_v: expected >= 0"),
    (FATLaw, "v_nom", 0.0, r"parameter v_nom: expected > 0"),
    (FATLaw, "n_norm", -1.0, r"parameter n_norm: expected >= 0"),
    (PIDLaw, "Kp", -1.0, r"parameter Kp: expected >= 0"),
    (PIDLaw, "KD", -7.0, r"parameter KD: expected >= 0"),
    (PIDLaw, "KI", -0.2, r"parameter KI: expected >= 0"),
    (PIDLaw, "u_max", 0.0, r"parameter u_max: expected > 0"),
    (PIDLaw, "f_v", 0.0, r"parameter f_v: expected > 0"),
    (PIDLaw, "delta", -1e-5, r"parameter delta: expected >= 0"),
    (PIDLaw, "Fs_pos", 0.5, r"parameter Fs_pos: expected >= Fc_pos"),
    (PIDLaw, "sigma0", math.nan, r"parameter sigma0: expected a finite number"),
])
def test_bad_parameters_are_refused(cls, name, value, message):
    law = cls(**{name: value})
    with pytest.raises(ControllerParameterError, match=message):
        law.reset(0.0)


def test_unknown_parameter_is_refused():
    with pytest.raises(ControllerParameterError, match=r"unknown parameter\(s\) \['kp'\]"):
        PIDLaw(kp=1.0)


def test_defaults_are_the_papers_gains_and_the_paper_preset_is_table_1():
    """Table 1's gains are the defaults; what the FAT's defaults change (sigma_f 0.001, Qf_inv 100, the direction
    basis with c_d = 1, de_filtered, the 150 Hz damping estimate: docs/controllers.md) the paper preset restores; both laws
    share every non-adaptive default (the friction estimate's velocity, eq (8)'s stuck step, f_v, f_vd)."""
    fat, pid = FATLaw().p, PIDLaw().p
    assert (fat["m"], fat["Kc"], fat["k0"], fat["k1"]) == (0.1425, 1.0, pytest.approx(8e3), pytest.approx(4.0))
    assert (fat["Qf_inv"], fat["sigma_f"], fat["basis"], fat["de_filtered"], fat["c_d"]) == (100.0, 0.001, 2, 1, 1.0)
    table1 = FATLaw(**PAPER_PRESET).p
    assert (table1["Qf_inv"], table1["sigma_f"], table1["basis"]) == (paper.FAT_TABLE1["Qf_inv"], 0.1, 0)
    assert (table1["de_filtered"], table1["f_vd"], table1["stick_gain"]) == (0, 0.0, 0.0)
    shared = ("friction_velocity", "stick_gain", "f_v", "f_vd", "delta", "phi", "f_max", "breakaway_release",
              "sigma0", "sigma1")
    assert {k: fat[k] for k in shared} == {k: pid[k] for k in shared}
    assert (pid["Kp"], pid["KD"], pid["KI"]) == (pytest.approx(1e4), pytest.approx(7.0), pytest.approx(0.2))
    x = paper.X_IDENTIFIED
    assert fat["Fs_neg"] == pytest.approx(x["neg"]["alpha0"] + x["neg"]["alpha1"])
    assert fat["sigma2_pos"] == pytest.approx(10.8) and fat["vs_neg"] == pytest.approx(1.837e-4)
    assert fat["u_max"] == pid["u_max"] == 10.0


# --- the sampled API ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls, params", [(FATLaw, {}), (PIDLaw, {}), (FATLaw, {"f_vd": 150.0}), (PIDLaw, {"f_vd": 150.0}),
                                         (FATLaw, {"de_filtered": 1}),
                                         (FATLaw, {"de_filtered": 1, "c_v": 6.0, "n_norm": 18.0})])
def test_compute_commits_nothing_and_state_replays(cls, params):
    law = cls(**params)
    law.reset(0.0)
    h = 0.0025
    inputs = [(k * h, 1e-7 * round(2e-3 * k * h / 1e-7 * 0.9), 2e-3 * k * h, 2e-3, 0.0) for k in range(200)]
    for k, inp in enumerate(inputs[:100]):
        law.compute(*inp)
        law.advance(h)
    saved = json.loads(json.dumps(law.get_state()))  # JSON round trip: the FMU stores it that way
    u1 = law.compute(*inputs[100])
    assert law.compute(*inputs[100]) == u1  # repeated compute: same answer
    assert json.loads(json.dumps(law.get_state()))["law"] == saved["law"]  # and no committed change
    first = []
    for inp in inputs[100:]:
        first.append(law.compute(*inp))
        law.advance(h)
    law.set_state(saved)
    second = []
    for inp in inputs[100:]:
        second.append(law.compute(*inp))
        law.advance(h)
    assert first == second  # bit-identical


@pytest.mark.parametrize("cls", [FATLaw, PIDLaw])
def test_advance_without_compute_is_refused(cls):
    law = cls()
    law.reset(0.0)
    with pytest.raises(RuntimeError, match=r"advance: no sample computed"):
        law.advance(0.0025)


def test_output_is_clipped():
    law = PIDLaw(u_max=2.0)
    law.reset(0.0)
    assert law.compute(0.0, 0.0, 1e-2, 0.0, 0.0) == 2.0
    assert law.compute(0.0, 0.0, -1e-2, 0.0, 0.0) == -2.0


# --- one closed loop on the plain classes -----------------------------------------------------------------
def test_closed_loop_x_cubic_5mms():
    """The paper's x run (scenarios/x_cubic_5mms.toml) on the master's plain back end: the plant's x preset
    differs from the controller's model (ripple, Kfv, droop, drift, quantized encoder).  The FAT within the
    paper's bounds; the published PID (eqs 7-8 with v_hat) far behind both the FAT and the fair PID, which gets
    every non-adaptive part the FAT has."""
    import pztsim

    res = pztsim.run(ROOT / "scenarios" / "x_cubic_5mms.toml", backend="plain")
    fat, pid, paper_pid = (res.runs[k].metrics for k in ("fat", "pid-karnopp", "pid-paper"))
    assert fat["max_moving_error_m"] <= 5e-6  # paper: mid-move lag < 10 um
    assert fat["steady_state_error_m"] <= 0.3e-6
    assert fat["max_moving_error_m"] < 0.5 * paper_pid["max_moving_error_m"]
    assert pid["max_moving_error_m"] < 0.5 * paper_pid["max_moving_error_m"]


@pytest.mark.parametrize("cls", [FATLaw, PIDLaw])
def test_the_damping_term_reads_its_own_velocity_estimate(cls):
    """f_vd = 0: the damping term's de is the shared estimate's; f_vd > 0: its own filter of that bandwidth
    (a pztctl.velocity filter of bandwidth f_vd, run alongside here), which follows a velocity step faster."""
    h = 0.0025
    update = {"de_filtered": 0} if cls is FATLaw else {}  # the FAT's update law's de: the control law's too
    shared, own = cls(f_vd=0.0, **update), cls(f_vd=150.0, **update)
    for law in (shared, own):
        law.reset(0.0)
    ref = VelocityFilter(150.0)
    for k in range(12):
        x = 0.0 if k < 4 else 1e-3 * (k - 3) * h  # at rest, then 1 mm/s
        for law in (shared, own):
            law.compute(k * h, x, x, 0.0, 0.0)
        _, v_ref = ref.estimate(x)
        assert shared.de_d == shared.de
        assert own.de == shared.de and own.de_d == pytest.approx(-v_ref, abs=1e-15)
        for law in (shared, own):
            law.advance(h)
        ref.advance(h)
    assert abs(own.de_d + 1e-3) < 0.2 * abs(shared.de + 1e-3)  # closer to the true -1 mm/s


def test_the_update_laws_velocity_error_can_see_the_reference_through_the_same_filter():
    """A slide that follows a constant-acceleration reference exactly (x_meas = x_ref): the velocity filter's
    estimate lags (about 14.8 ms times a at f_v = 20 Hz, 400 Hz), so de = v_ref - v_hat reads that lag as a
    velocity error; with de_filtered = 1 the reference goes through the same filter and de is zero.  The
    control law's damping term keeps v_ref - v_hat (same command), only the update law's s changes."""
    h, a = 0.0025, 0.03
    raw, filt = FATLaw(de_filtered=0, f_vd=0.0), FATLaw(de_filtered=1, f_vd=0.0)  # the damping term on v_hat
    for law in (raw, filt):
        law.reset(0.0)
    for k in range(400):
        t = k * h
        x, v = 0.5 * a * t * t, a * t
        u_raw, u_filt = raw.compute(t, x, x, v, a), filt.compute(t, x, x, v, a)
        assert filt.de_d == raw.de_d == raw.de
        assert filt.de == pytest.approx(0.0, abs=1e-12)
        if k == 0:
            assert u_filt == u_raw
        for law in (raw, filt):
            law.advance(h)
    assert raw.de == pytest.approx(0.0148 * a, rel=0.01)  # the filter's lag, read as a velocity error
    assert filt.s == pytest.approx(filt.feedback.bP[0] * filt.e, abs=1e-15)  # s sees the position error only


def test_de_filtered_is_a_switch():
    for bad in (2, -1, 0.5, True):
        with pytest.raises(ControllerParameterError, match=r"de_filtered: expected 0 or 1"):
            FATLaw(de_filtered=bad).reset(0.0)


def test_velocity_terms_are_bounded_one_per_direction_and_off_by_default():
    """c_v > 0 adds [c_v max(r, 0), c_v min(r, 0)], r = v_ref / v_nom clipped to [-1, 1], to the directional
    basis (20 terms); c_v = 0 (the default) and the paper's basis have none."""
    assert velocity_terms(2.5e-3, 5e-3, 6.0) == [3.0, 0.0]
    assert velocity_terms(-2.5e-3, 5e-3, 6.0) == [0.0, -3.0]
    assert velocity_terms(8e-3, 5e-3, 6.0) == [6.0, 0.0] and velocity_terms(-1.0, 5e-3, 6.0) == [0.0, -6.0]
    assert velocity_terms(0.0, 5e-3, 6.0) == [0.0, 0.0]
    for params, n in [({}, 2), ({"c_v": 6.0}, 4), ({"basis": 1}, 18), ({"basis": 1, "c_v": 6.0}, 20), ({"basis": 0}, 17)]:
        # (c_v with basis = 0 is refused)
        law = FATLaw(**params)
        law.reset(0.0)
        law.compute(0.0, 0.0, 0.0, 4e-3, 0.0)
        assert len(law.W) == len(law.feedback.Z) == n
    assert law.f_hat == 0.0


def test_the_normalized_gradient_bounds_the_gain_along_the_basis():
    """One update step from W = 0: the plain gradient's f_hat change is -h Qf_inv |Z|^2 s, growing with
    |Z|^2 (the velocity terms add up to c_v^2); with n_norm it is -h Qf_inv min(|Z|^2, n_norm) s."""
    h, e, v = 0.0025, 1e-6, 8e-3  # the reference beyond v_nom: the velocity term saturated at c_v
    steps = {}
    for name, params in [("plain", {"c_v": 6.0, "sigma_f": 0.0}), ("norm", {"c_v": 6.0, "n_norm": 18.0, "sigma_f": 0.0}),
                         ("small", {"n_norm": 100.0, "sigma_f": 0.0})]:
        law = FATLaw(basis=1, c_d=3.0, Qf_inv=10.0, **params)  # the 18-term basis: |Z|^2 = 18 (+ c_v^2)
        law.reset(0.0)
        law.compute(0.0, 0.0, e, v, 0.0)
        Z = list(law.feedback.Z)
        law.advance(h)
        zz = sum(z * z for z in Z)
        df = sum(w * z for w, z in zip(law.W, Z))  # f_hat at the same Z after the step
        steps[name] = (df, zz, law.s)
    df, zz, s = steps["plain"]
    assert zz == pytest.approx(18.0 + 36.0, rel=1e-6)
    assert df == pytest.approx(-h * 10.0 * zz * s, rel=1e-9)
    df, zz, s = steps["norm"]
    assert df == pytest.approx(-h * 10.0 * 18.0 * s, rel=1e-9)
    df, zz, s = steps["small"]  # |Z|^2 = 18 < n_norm: the plain gradient
    assert df == pytest.approx(-h * 10.0 * zz * s, rel=1e-9)


@pytest.mark.parametrize("law_cls, gains", [(FATLaw, {"ki": 2.0e5, "Qf_inv": 0.0}), (PIDLaw, {"KI": 2.0e5})])
def test_the_fat_integral_is_the_pids_with_its_anti_windup(law_cls, gains):
    """The FAT's optional ki adds ki int e to its feedback: the rectangle rule over each step, frozen while the
    command is pinned at u_max in the direction of e (the PID's integral, common.IntegralAction).  A constant
    error of 2 um without friction compensation or learning: the command grows by ki e h per step (0.001 V) until
    it reaches u_max = 10 V, and the integral holds there; the sign of e reversed, it integrates again."""
    law = law_cls(friction_model=0, **gains)
    law.reset(0.0)
    h, e = 0.0025, 2e-6
    k = 8000.0 if law_cls is FATLaw else 1e4  # k0 [N/m] / Kp [V/m], Kc = 1 N/V
    u = []
    for i in range(3):
        u.append(law.compute(i * h, 0.0, e, 0.0, 0.0))
        law.advance(h)
    assert u == pytest.approx([k * e + 2.0e5 * e * h * i for i in range(3)], rel=1e-12)
    law.feedback.integ.value = 10.0 / 2.0e5  # the command beyond u_max: saturated in the direction of e
    law.compute(3 * h, 0.0, e, 0.0, 0.0)
    law.advance(h)
    assert law.feedback.integ.value == 10.0 / 2.0e5
    law.compute(4 * h, 0.0, -e, 0.0, 0.0)  # e < 0 against the saturated command: integrates
    law.advance(h)
    assert law.feedback.integ.value == pytest.approx(10.0 / 2.0e5 - e * h, rel=1e-12)


def test_the_fat_integral_is_off_by_default():
    assert FATLaw().p["ki"] == 0.0 and PAPER_PRESET.get("ki", 0.0) == 0.0
