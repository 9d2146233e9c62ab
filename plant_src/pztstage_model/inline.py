"""The integrator's inner loop with the right-hand side written out in it (``PZTStageModel._integrate``).

model.py holds the readable pieces: the right-hand side as a closure (``PZTStageModel._fast_rhs``, tested
against the readable ``rhs`` and an independent one) and the Dormand-Prince tableau.  The loop that
runs them is the costly part of a step (40 right-hand-side evaluations per 2.5 ms in stick-slip, 24 in a
closed loop), and a Python call with its tuple of results is about a quarter of one evaluation.  So the
loop is generated here once, at import, from LOOP below: every ``RHS(k; t, x, v, z)`` line becomes the
body of the closure with the stage's arguments bound to names first.  The operations are the closure's,
in the same order, on the same operands: the floats are the same, bit for bit, as calling it
(tests/test_plant_inline.py runs the generated loop against the loop that calls ``_fast_rhs``).

exprb.py's exprb43 loop is generated the same way from its own template: the right-hand side of its stages is
RHS_BODY too, and the set-up (SETUP) and the error test of a substep (ACCEPT) are the pieces below, written
where a line of either template names them.  So the equations, and the step-size control's accept test, are
written once.
"""

import re

# The closure's body (model.PZTStageModel._fast_rhs), for arguments named t_, x_, v_, z_ (bound one by one, no
# tuple: {a0}..{a3} are the RHS line's four arguments, {args} all of them); the k-th stage's derivatives land in
# {k}x, {k}v, {k}z ({k}x is v, the same float the closure returns).
RHS_BODY = """\
t_ = {a0}
x_ = {a1}
v_ = {a2}
z_ = {a3}
r_ = v_ * inv_vs
g_ = (Fc + dF * exp(-r_ * r_)) * (1.0 + rip * sin(kr * x_)) * (1.0 + drift * t_)
{k}z = v_ - s0d * v_ * z_ / g_
if inv_vd:
    q_ = v_ * inv_vd
    damp_ = czd * exp(-q_ * q_) * {k}z
else:
    damp_ = czd * {k}z
if su * v_ < vlim:
    {k}v = c0 - cv * v_ - cz * z_ - damp_
else:
    {k}v = c0_free - cv_free * v_ - cz * z_ - damp_
{k}x = v_
"""

# The loops' set-up (both loops' first lines): the tolerances, the stops, the state, the direction.
SETUP = """\
rtol = self.p["rtol"]
ax, av, az = self._tol_scale
z_to_phi = self._z_to_phi
x_min, x_max = self.p["x_min"], self.p["x_max"]
t, x, v, z = self.t, self.x, self.v, self.z
d = self._direction(v, z)
"""

# A substep's test (in both loops, after the solution xn, vn, zn and its error estimate ex, ev, ez): the
# weighted error norm, the substep budget, and a rejected substep: h shrunk and the substep tried again
# (``continue``), or the state set to NaN and the loop left where the error is NaN.
ACCEPT = """\
phi = abs(zn) * z_to_phi  # a lower bound of the bristle load sigma0 |z| / g
azl = az * (_LOOSE_MAX - (_LOOSE_MAX - 1.0) * phi / _PHI_TIGHT) if phi < _PHI_TIGHT else az
err = max(abs(ex) / (ax + rtol * abs(xn)),
          abs(ev) / (av + rtol * abs(vn)),
          abs(ez) / (azl + rtol * abs(zn)))
self.n_substeps += 1
if self.n_substeps > self._budget_end:
    self._over_budget(t_end, t, hh, x, v, z)
if not err <= 1.0:  # rejected (or NaN)
    if err != err:  # a non-finite state or input: stop here, the caller sees NaN
        self.t, self.x, self.v, self.z = t_end, nan, nan, nan
        return
    h = hh * max(_SHRINK_MIN, _SAFETY * err ** -0.25)
    if h <= 1e-15 * (1.0 + abs(t)):
        raise FloatingPointError(f"PZTStageModel: integrator step underflow at t = {t!r} s "
                                 f"(x={x!r}, v={v!r}, z={z!r})")
    continue
"""
PIECES = {"SETUP": SETUP, "ACCEPT": ACCEPT}

# PZTStageModel._integrate (its docstring is model.py's); RHS lines are expanded with RHS_BODY.
LOOP = """\
def _integrate(self, t_end):
    SETUP
    (Fc, dF, inv_vs, rip, kr, drift, s0d, inv_vd, czd, su, vlim, c0, cv, cz, c0_free,
     cv_free) = self._rhs_constants(d)
    h = self.h_next if self.h_next > 0.0 else min(t_end - t, 1e-4)
    RHS(k1; t, x, v, z)
    while True:
        hh = t_end - t
        last = h * 1.01 >= hh  # stretch by up to 1 % rather than leave a sliver (as DOPRI5)
        if not last:
            hh = h
        q = hh * _A21
        RHS(k2; t + _C2 * hh, x + q * k1x, v + q * k1v, z + q * k1z)
        RHS(k3; t + _C3 * hh, x + hh * (_A31 * k1x + _A32 * k2x), v + hh * (_A31 * k1v + _A32 * k2v), z + hh * (_A31 * k1z + _A32 * k2z))
        RHS(k4; t + _C4 * hh, x + hh * (_A41 * k1x + _A42 * k2x + _A43 * k3x), v + hh * (_A41 * k1v + _A42 * k2v + _A43 * k3v), z + hh * (_A41 * k1z + _A42 * k2z + _A43 * k3z))
        RHS(k5; t + _C5 * hh, x + hh * (_A51 * k1x + _A52 * k2x + _A53 * k3x + _A54 * k4x), v + hh * (_A51 * k1v + _A52 * k2v + _A53 * k3v + _A54 * k4v), z + hh * (_A51 * k1z + _A52 * k2z + _A53 * k3z + _A54 * k4z))
        RHS(k6; t + hh, x + hh * (_A61 * k1x + _A62 * k2x + _A63 * k3x + _A64 * k4x + _A65 * k5x), v + hh * (_A61 * k1v + _A62 * k2v + _A63 * k3v + _A64 * k4v + _A65 * k5v), z + hh * (_A61 * k1z + _A62 * k2z + _A63 * k3z + _A64 * k4z + _A65 * k5z))
        xn = x + hh * (_B1 * k1x + _B3 * k3x + _B4 * k4x + _B5 * k5x + _B6 * k6x)
        vn = v + hh * (_B1 * k1v + _B3 * k3v + _B4 * k4v + _B5 * k5v + _B6 * k6v)
        zn = z + hh * (_B1 * k1z + _B3 * k3z + _B4 * k4z + _B5 * k5z + _B6 * k6z)
        RHS(k7; t + hh, xn, vn, zn)
        ex = hh * (_E1 * k1x + _E3 * k3x + _E4 * k4x + _E5 * k5x + _E6 * k6x + _E7 * k7x)
        ev = hh * (_E1 * k1v + _E3 * k3v + _E4 * k4v + _E5 * k5v + _E6 * k6v + _E7 * k7v)
        ez = hh * (_E1 * k1z + _E3 * k3z + _E4 * k4z + _E5 * k5z + _E6 * k6z + _E7 * k7z)
        ACCEPT
        reversal = d * vn < 0.0
        if reversal or xn > x_max or xn < x_min:
            # an event inside this step: cut the step there (see _land)
            stages = ((k1x, k3x, k4x, k5x, k6x, k7x), (k1v, k3v, k4v, k5v, k6v, k7v),
                      (k1z, k3z, k4z, k5z, k6z, k7z))
            if self._land(t, x, v, z, hh, stages, reversal, d):
                return
        t += hh
        x, v, z = xn, vn, zn
        k1x, k1v, k1z = k7x, k7v, k7z
        h = hh * (min(_GROW_MAX, _SAFETY * err ** -0.2) if err > 1e-10 else _GROW_MAX)
        self.h_next = h
        if last:
            break
    self.t, self.x, self.v, self.z = t, x, v, z
"""


def expand(loop: str = LOOP, body: str = RHS_BODY) -> str:
    """``loop``'s source with every ``RHS(k; args)`` line replaced by ``body`` and every line that names a piece
    of PIECES alone replaced by that piece, at that line's indentation."""
    out = []
    for line in loop.splitlines():
        stripped = line.lstrip()
        indent = line[:len(line) - len(stripped)]
        if stripped in PIECES:
            out.extend(indent + b for b in PIECES[stripped].splitlines())
        elif stripped.startswith("RHS("):
            k, args = stripped[len("RHS("):-1].split(";", 1)
            each = _split(args)
            out.extend(indent + b for b in body.format(k=k.strip(), args=args.strip(), **each).splitlines())
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def _split(args: str) -> dict:
    """{a0: .., a3: ..}: the four arguments of an RHS line, split at its top-level commas.  Bound one by one, each
    is evaluated after the names before it are bound, so none may name t_, x_, v_ or z_ (ValueError)."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(args):
        depth += (ch in "([{") - (ch in ")]}")
        if ch == "," and depth == 0:
            parts.append(args[start:i].strip())
            start = i + 1
    parts.append(args[start:].strip())
    if len(parts) != 4 or any(re.search(r"\b[txvz]_\b", a) for a in parts):
        raise ValueError(f"inline.expand: expected RHS(k; t, x, v, z), four arguments without t_, x_, v_, z_; "
                         f"got {args!r}")
    return {f"a{i}": a for i, a in enumerate(parts)}


def compile_loop(namespace: dict, body: str = RHS_BODY, loop: str = LOOP, name: str = "pztstage_model.inline"):
    """The function ``loop`` defines (by default ``_integrate``), expanded, with globals ``namespace`` (model.py's:
    the tableau, math's exp, sin, nan; exprb.py's own module globals); ``name`` names its source in tracebacks."""
    found = {}
    code = compile(expand(loop, body), f"<{name}>", "exec")
    exec(code, namespace, found)  # noqa: S102 - our own template, expanded above
    (function,) = found.values()
    return function
