"""Drive-train mechanics: two-mass resonances (eq. 3-65, 4-5), backlash, reductions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from sim_core import GEISS_AXES, SolverConfig, Triangle, simulate, with_overrides
from sim_core.analytic import two_mass_frequencies, velocity_loop_tf
from sim_core.mechanics import four_mass, reduce_linear

from ._helpers import frictionless


def test_series_stiffness_and_damping_eq_3_65_3_66() -> None:
    train = GEISS_AXES["X"].params.train
    tm = reduce_linear(train, 27.3e-4)  # type: ignore[arg-type]
    k = 1.0 / (1.0 / train.k_12 + 1.0 / train.k_S + 1.0 / train.k_Mn)  # type: ignore[union-attr]
    assert tm.k == pytest.approx(k)
    assert tm.k < min(train.k_12, train.k_S, train.k_Mn)  # type: ignore[union-attr]
    assert tm.d == pytest.approx(2 * 0.05 * math.sqrt(tm.m_2 * tm.k))
    fm = four_mass(train, 27.3e-4)  # type: ignore[arg-type]
    # the four masses lumped either side of the screw spring give the two-mass model back
    assert fm.m[0] + fm.m[1] + fm.m[2] == pytest.approx(tm.m_1, rel=1e-12)
    assert fm.m[3] == pytest.approx(tm.m_2)
    assert 1.0 / (1.0 / fm.k_12 + 1.0 / fm.k_23 + 1.0 / fm.k_34) == pytest.approx(tm.k)


@pytest.mark.parametrize("name", ["Y1", "B"])
def test_resonance_from_sweep_matches_analytic(name: str) -> None:
    # light damping (D = 0.005) so peak and dip stand out even when they are 2 % apart (B)
    axis = frictionless(name, kv=0.0, K_i_w=0.0, f_lp=0.0, D=0.005)
    axis = with_overrides(axis, {"K_p_w": 0.01 * axis.config.speed.K_p_w})
    w_0, w_N, _ = two_mass_frequencies(axis.params.two_mass(x_L=0.0))  # swept at x = 0
    f_0, f_N = w_0 / (2 * math.pi), w_N / (2 * math.pi)
    T, fs = 2.0, 8000.0
    t = np.arange(int(T * fs) + 2) / fs
    tau = 0.2 * axis.config.speed.tau_max * signal.chirp(t, 0.3 * f_N, T, 2.0 * f_0)
    r = simulate(axis, _hold(), T, excitation=tau, solver=SolverConfig(T_rec=1 / fs))
    f = np.fft.rfftfreq(r.t.size, 1 / fs)
    # motor-speed FRF times j w: the rigid-body 1 / (J s) roll-off taken out
    H = np.fft.rfft(r.w_M) / np.fft.rfft(r.tau_M) * f
    band = (f > 0.5 * f_N) & (f < 1.8 * f_0)
    f_peak = f[band][np.argmax(np.abs(H[band]))]
    f_dip = f[band][np.argmin(np.abs(H[band]))]
    assert f_peak == pytest.approx(f_0, rel=0.01)
    assert f_dip == pytest.approx(f_N, rel=0.01)


def _hold():
    from sim_core import Step

    return Step(0.0)


def test_velocity_loop_tf_eq_4_6_against_direct_closure() -> None:
    """eq. 4-6 equals K_p G / (1 + K_p G) with G the undamped two-mass motor-speed plant."""
    tm = GEISS_AXES["Y1"].params.two_mass()
    w_0, _, lam = two_mass_frequencies(tm)
    J_1, J_2 = tm.J_1, tm.m_2 * tm.r**2
    theta = J_1 + J_2
    K_p = 5.0
    num, den = velocity_loop_tf(K_p, theta, lam, w_0)
    # G = (J_2 s^2 + k') / (s (J_1 J_2 s^2 + k' theta)), k' = k r^2 (torsional at the motor)
    kt = tm.k * tm.r**2
    G_num = np.array([J_2, 0.0, kt]) * K_p
    G_den = np.array([J_1 * J_2, 0.0, kt * theta, 0.0])
    cl_den = np.polyadd(G_den, G_num)
    s = 1j * np.linspace(10.0, 3000.0, 50)
    ref = np.polyval(G_num, s) / np.polyval(cl_den, s)
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), ref, rtol=1e-9)
    assert lam == pytest.approx(J_1 / theta)


def test_backlash_dead_band_shows_on_reversal() -> None:
    """Motor-side minus load-side position jumps by the play b when the motion reverses."""
    b = 20e-6
    axis = with_overrides(GEISS_AXES["X"], {"backlash": b})
    r = simulate(axis, Triangle(0.01, 0.05, 0.0, 1, 0.01), 0.5)
    gap = r.x_M - r.x_L
    fwd = gap[(r.t > 0.1) & (r.t < 0.2)]
    back = gap[(r.t > 0.3) & (r.t < 0.4)]
    assert np.mean(fwd) - np.mean(back) == pytest.approx(b, rel=0.1)


def _chain_eigenfrequencies(fm) -> np.ndarray:
    """Undamped eigenfrequencies (rad/s) of the free four-mass chain."""
    k1, k2, k3 = fm.k_12, fm.k_23, fm.k_34
    K = np.array([[k1, -k1, 0, 0], [-k1, k1 + k2, -k2, 0], [0, -k2, k2 + k3, -k3], [0, 0, -k3, k3]])
    M = np.diag(fm.m)
    ev = np.linalg.eigvals(np.linalg.solve(M, K)).real
    return np.sqrt(np.sort(ev[ev > 1e-6 * ev.max()]))


def test_four_mass_lowest_mode_from_sweep() -> None:
    """The four-mass chain in the kernel: the sweep finds its lowest eigenfrequency, which
    the reduced two-mass model approximates (Zirn: the dominant mode)."""
    axis = frictionless("Y1", kv=0.0, K_i_w=0.0, f_lp=0.0, D=0.005, n_masses=4)
    axis = with_overrides(axis, {"K_p_w": 0.01 * axis.config.speed.K_p_w})
    fm = four_mass(axis.params.train, axis.params.motor.J_M, 0.0)  # type: ignore[arg-type]
    f_1 = _chain_eigenfrequencies(fm)[0] / (2 * math.pi)
    f_two = two_mass_frequencies(axis.params.two_mass(x_L=0.0))[0] / (2 * math.pi)
    T, fs = 2.0, 8000.0
    t = np.arange(int(T * fs) + 2) / fs
    tau = 0.2 * axis.config.speed.tau_max * signal.chirp(t, 0.4 * f_1, T, 2.0 * f_1)
    r = simulate(axis, _hold(), T, excitation=tau, solver=SolverConfig(T_rec=1 / fs))
    f = np.fft.rfftfreq(r.t.size, 1 / fs)
    H = np.fft.rfft(r.w_M) / np.fft.rfft(r.tau_M) * f
    band = (f > 0.6 * f_1) & (f < 1.8 * f_1)
    assert f[band][np.argmax(np.abs(H[band]))] == pytest.approx(f_1, rel=0.01)
    assert f_two == pytest.approx(f_1, rel=0.15)


def test_four_mass_move_balances_energy_and_tracks_two_mass() -> None:
    from sim_core import Trapezoid

    prof = Trapezoid(0.1, 0.5, 2.0, 0.0, 0.01)
    two = simulate(GEISS_AXES["X"], prof, 0.5)
    four = simulate(with_overrides(GEISS_AXES["X"], {"n_masses": 4}), prof, 0.5)
    assert np.max(np.abs(four.e - two.e)) < 0.01 * np.max(np.abs(two.e))
    s = four.signal
    total = s("E_cu") + s("E_loss") + s("E_ext") + s("E_stored")
    assert total[-1] == pytest.approx(s("E_el")[-1], rel=0.01)


def test_screw_stiffness_follows_the_nut() -> None:
    """Clamped at both ends, the screw is softest with the nut at mid-span: the resonance
    found by a sweep at mid-travel is lower than at the travel start, each as predicted."""
    found = []
    for x in (0.0, 0.75):
        axis = frictionless("Y1", kv=0.0, K_i_w=0.0, f_lp=0.0, D=0.005)
        axis = with_overrides(axis, {"K_p_w": 0.01 * axis.config.speed.K_p_w})
        f_0 = two_mass_frequencies(axis.params.two_mass(x_L=x))[0] / (2 * math.pi)
        T, fs = 2.0, 8000.0
        t = np.arange(int(T * fs) + 2) / fs
        tau = 0.2 * axis.config.speed.tau_max * signal.chirp(t, 0.5 * f_0, T, 1.6 * f_0)
        from sim_core import Step

        r = simulate(axis, Step(x, x), T, excitation=tau, solver=SolverConfig(T_rec=1 / fs))
        f = np.fft.rfftfreq(r.t.size, 1 / fs)
        H = np.fft.rfft(r.w_M) / np.fft.rfft(r.tau_M) * f
        band = (f > 0.7 * f_0) & (f < 1.4 * f_0)
        f_peak = f[band][np.argmax(np.abs(H[band]))]
        assert f_peak == pytest.approx(f_0, rel=0.01), x
        found.append(f_peak)
    assert found[1] < 0.95 * found[0]
