"""The drive kernel against an independent integrator: scipy's ``solve_ivp`` (issue 15).

The same plant equations, written here from the thesis and the parameter records (not from
the kernel's step functions or packed arrays), are integrated by DOP853 at rtol 1e-10 (its
own error, checked against a run with ``max_step = T_c / 8``, was < 2e-11 of each state)
with the current loop open: each current period's voltage, as the kernel applied it, held
over that period (averaged inverter). Both start from the kernel's state at ``T0``, on a
window where the axis accelerates at 2 m/s^2 through 0.1 m/s, far from the friction's
sticking bands, so every term of the model is smooth there:

* d/q voltages (eq. 3-24..3-34): ``L_d di_d/dt = u_d - R_s i_d + p w_M L_q i_q``,
  ``L_q di_q/dt = u_q - R_s i_q - p w_M (L_d i_d + psi_f)``; torque
  ``tau_M = 1.5 p (psi_f i_q + (L_d - L_q) i_d i_q)`` (eq. 3-9);
* two-mass train (eq. 3-65/3-66): ``J_1 dw_M/dt = tau_M - tau_b - r F_a``,
  ``m_2 dv_L/dt = F_a - F_f``, ``F_a = k(x_L) (r theta_M - x_L) + d (r w_M - v_L)`` with the
  screw stiffness at the nut's position; bearing ``tau_b = (T_f + k_Td |F_a|) sgn w_M +
  B_M w_M`` (eq. 3-50); nut + guideway ``F_f`` Stribeck (eq. 3-77) plus ``F_0 + c_gw v``
  (eq. 3-72/3-73);
* rigid body: ``J_eq dw_M/dt = tau_M - tau_b - r F_f(r w_M)``, ``J_eq = J_1 + m_2 r^2``
  (no nut force in one body, so no load-dependent bearing term, as in the kernel).

The kernel's splitting (trapezoidal currents with the speed of the step's start, torque of
the mid-step currents, semi-implicit Euler mechanics) is first order: its error against the
reference must be within the tolerances below at the default step and fall with the step
(4 plant sub-steps: below 0.3 of it; first order gives 0.25).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim_core import GEISS_AXES, Axis, SimulationResult, SolverConfig, Trapezoid, simulate

T_C = SolverConfig().T_c
PROF = Trapezoid(target=0.5, v_max=0.25, a_max=2.0, x0=0.1)
T0 = 0.05  # s: 0.1 m/s, accelerating
N = 160  # current periods compared: 10 ms, 1.5 periods of the Y1 train's 149 Hz mode

# Tolerances at the default plant step (measured: Y1 two-mass / X rigid)
TOL_I = 4e-3  # currents, of the peak |i_q|        (1.9e-3 / 2.7e-3)
TOL_W = 1e-3  # motor speed, of the peak |w_M|     (3.2e-4 / 5.9e-4)
TOL_X = 1e-6  # load position, m                   (0.53 um / 0.59 um)
TOL_DEFL = 0.03e-6  # spring deflection r theta_M - x_L, m (0.010 um of 3.7..3.9 um)
CONVERGENCE = 0.3  # error with 4 sub-steps / error with 1

Rhs = Callable[[float, np.ndarray, float, float], list[float]]


def _kernel(axis: Axis, rigid: bool, n_sub: int) -> tuple[SimulationResult, int]:
    solver = SolverConfig(T_rec=T_C, n_sub=n_sub)
    r = simulate(axis, PROF, T0 + (N + 2) * T_C, solver=solver, rigid=rigid)
    k0 = round(T0 / T_C) - 1  # record k is the state at (k + 1) T_c
    assert abs(r.t[k0] - T0) < 1e-12
    return r, k0


def _plant(axis: Axis, rigid: bool, psi_scale: float = 1.0) -> Rhs:
    """``dy/dt`` of ``y = (i_d, i_q, theta_M, w_M, x_L, v_L)`` at held ``u_d``, ``u_q``."""
    P = axis.params
    m, tm, fr, br, gw = P.motor, P.two_mass(), P.friction, P.bearing, P.guideway
    R, L_d, L_q, p = m.R_s, m.L_d, m.L_q, m.p
    psi = m.psi_f * psi_scale
    r, J_1, m_2, d = tm.r, tm.J_1, tm.m_2, tm.d
    J_eq = J_1 + m_2 * r * r
    F_0 = gw.F_0 if gw is not None else 0.0
    c_gw = gw.c_gw if gw is not None else 0.0

    def slide(v: float) -> float:
        g = fr.F_c + (fr.F_s - fr.F_c) * math.exp(-(abs(v / fr.v_s) ** fr.delta))
        return (g + F_0) * math.copysign(1.0, v) + (fr.sigma + c_gw) * v

    def rhs(t: float, y: np.ndarray, u_d: float, u_q: float) -> list[float]:
        i_d, i_q, th, w, x, v = y
        w_e = p * w
        di_d = (u_d - R * i_d + w_e * L_q * i_q) / L_d
        di_q = (u_q - R * i_q - w_e * (L_d * i_d + psi)) / L_q
        tau = 1.5 * p * (psi * i_q + (L_d - L_q) * i_d * i_q)
        if rigid:
            tau_b = br.T_f * math.copysign(1.0, w) + br.B_M * w
            dw = (tau - tau_b - r * slide(r * w)) / J_eq
            return [di_d, di_q, w, dw, r * w, r * dw]
        F_a = P.two_mass(x_L=x).k * (r * th - x) + d * (r * w - v)
        tau_b = (br.T_f + br.k_Td * abs(F_a)) * math.copysign(1.0, w) + br.B_M * w
        return [di_d, di_q, w, (tau - tau_b - r * F_a) / J_1, v, (F_a - slide(v)) / m_2]

    return rhs


def _states(res: SimulationResult, sl: slice | int, r: float) -> np.ndarray:
    return np.column_stack(
        [res.i_d[sl], res.i_q[sl], res.x_M[sl] / r, res.w_M[sl], res.x_L[sl], res.v_L[sl]]
    )


def _reference(res: SimulationResult, k0: int, rhs: Rhs, r: float) -> np.ndarray:
    """solve_ivp from record ``k0``, restarted every period with that period's voltages."""
    y = _states(res, k0, r)[0]
    u_d, u_q = res.signal("u_d"), res.signal("u_q")
    out = np.empty((N, 6))
    for i in range(N):
        j = k0 + 1 + i  # record j: the voltage held over the period ending at its state
        sol = solve_ivp(
            rhs, (0.0, T_C), y, method="DOP853", rtol=1e-10, atol=1e-13, args=(u_d[j], u_q[j])
        )
        assert sol.success, sol.message
        y = sol.y[:, -1]
        out[i] = y
    return out


def _errors(axis: Axis, rigid: bool, n_sub: int, psi_scale: float = 1.0) -> dict[str, float]:
    res, k0 = _kernel(axis, rigid, n_sub)
    r = axis.params.two_mass().r
    ref = _reference(res, k0, _plant(axis, rigid, psi_scale), r)
    ker = _states(res, slice(k0 + 1, k0 + 1 + N), r)
    d = np.abs(ker - ref)
    return {
        "i": float(d[:, :2].max() / np.abs(ker[:, 1]).max()),
        "w": float(d[:, 3].max() / np.abs(ker[:, 3]).max()),
        "x": float(d[:, 4].max()),
        "defl": float(np.abs((r * ker[:, 2] - ker[:, 4]) - (r * ref[:, 2] - ref[:, 4])).max()),
    }


CASES = [("Y1", False), ("X", True)]


@pytest.mark.parametrize(("name", "rigid"), CASES, ids=["Y1-two-mass", "X-rigid"])
def test_kernel_follows_solve_ivp_and_converges_with_the_step(name: str, rigid: bool) -> None:
    axis = GEISS_AXES[name]
    e1 = _errors(axis, rigid, n_sub=1)
    assert e1["i"] < TOL_I, e1
    assert e1["w"] < TOL_W, e1
    assert e1["x"] < TOL_X, e1
    if not rigid:
        assert e1["defl"] < TOL_DEFL, e1
    e4 = _errors(axis, rigid, n_sub=4)
    for key in ("i", "w", "x") + (() if rigid else ("defl",)):
        assert e4[key] < CONVERGENCE * e1[key], (key, e1, e4)


def test_the_comparison_sees_a_one_percent_model_error() -> None:
    # the reference with psi_f 1 % high (torque and back-EMF): beyond the tolerances
    e = _errors(GEISS_AXES["Y1"], rigid=False, n_sub=1, psi_scale=1.01)
    assert e["i"] > TOL_I or e["w"] > TOL_W, e
