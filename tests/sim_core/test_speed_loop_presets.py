"""The GEISS speed-loop presets (Table C-9) on a speed-setpoint step (issue 15).

The step is taken with the position loop open (``kv = 0``) and the step fed to the speed
controller through the speed feedforward, the position loop at the speed-controller rate so
the setpoint steps at a speed-controller tick (with the default 1 kHz position loop the
feedforward is interpolated over the last position period, a 1 ms ramp: ~2 and ~7 points less
overshoot). The axis runs at 20 rad/s at the motor before the step (far from the friction's
sticking bands) and steps by +1 rad/s (5 N m from the P part, well below the 17.8 N m limit:
linear; the overshoot is within 0.5 points the same for 0.5 .. 2 rad/s and 10 .. 60 rad/s).
Overshoot is the peak beyond the new setpoint over the step, in %; the speed PI has an
integrator, so the new setpoint is the steady state.

The figures asserted are the ones documented next to the presets in ``sim_core.machines``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import pytest
from scipy import signal

from sim_core import GEISS_AXES, Axis, SolverConfig, simulate, with_overrides
from sim_core.profiles import Profile

W_1 = 20.0  # rad/s at the motor before the step
DW = 1.0  # rad/s step
SOLVER = SolverConfig(n_position=2, T_rec=2 * 62.5e-6)  # position = speed rate, 8 kHz records
TOL = 2.0  # percentage points


@dataclass(frozen=True)
class SpeedStep:
    """Load speed ``v_1`` (m/s, reached by a ramp over ``t_a`` s), ``v_2`` from ``t_s``."""

    x0: float
    v_1: float
    v_2: float
    t_a: float
    t_s: float

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        up = np.minimum(t, self.t_a)
        x = self.x0 + self.v_1 * (0.5 * up * up / self.t_a + (t - up))
        x = x + (self.v_2 - self.v_1) * np.maximum(t - self.t_s, 0.0)
        v = np.where(t >= self.t_s, self.v_2, self.v_1 * np.minimum(t / self.t_a, 1.0))
        a = np.where(t < self.t_a, self.v_1 / self.t_a, 0.0)
        return x, v, a


def _overshoot(axis: Axis, rigid: bool, t_a: float = 0.1, t_s: float = 0.4) -> dict[str, float]:
    """Overshoot (%) of the motor speed ``w_M`` and the load speed ``v_L`` on a step at
    ``t_s`` (s), after a ramp to ``W_1`` over ``t_a`` (s); 0.2 s recorded after the step."""
    ax = with_overrides(axis, {"kv": 0.0, "speed_feedforward": 1})
    r = ax.params.two_mass().r
    prof = SpeedStep(ax.x_min + 0.05, W_1 * r, (W_1 + DW) * r, t_a, t_s)
    # simulate takes any setpoint with sample(t) -> (x, v, a); no library profile is a
    # velocity step at speed (Sampled's finite differences would round it off)
    res = simulate(ax, cast(Profile, prof), t_s + 0.2, solver=SOLVER, rigid=rigid)
    after = res.t >= t_s
    before = (res.t > t_s - 0.01) & ~after
    assert np.ptp(res.w_M[before]) < 0.01 * DW  # settled before the step
    return {
        "w_M": 100.0 * (res.w_M[after].max() - (W_1 + DW)) / DW,
        "v_L": 100.0 * (res.v_L[after].max() / r - (W_1 + DW)) / DW,
    }


# documented in sim_core/machines.py (CONFIG_LINEAR): rigid w_M / two-mass v_L (at the load)
DOCUMENTED = {
    ("X", True): 65.0,
    ("X", False): 72.0,
    ("Y1", True): 32.0,
    ("Y1", False): 81.0,
    ("Z", True): 49.0,
    ("Z", False): 62.0,
}


@pytest.mark.parametrize(("name", "rigid"), list(DOCUMENTED), ids=lambda v: str(v))
def test_speed_step_overshoot_is_the_documented_one(name: str, rigid: bool) -> None:
    os = _overshoot(GEISS_AXES[name], rigid)
    assert os["v_L" if not rigid else "w_M"] == pytest.approx(DOCUMENTED[name, rigid], abs=TOL)
    if not rigid:
        # the flexible train rings: the load overshoots more than the motor
        assert os["v_L"] > os["w_M"] + 5.0


def _pi_on_inertia(J: float, K_p: float, K_i: float) -> float:
    """Overshoot (%) of the ideal continuous PI on a pure inertia,
    ``(K_p s + K_i) / (J s^2 + K_p s + K_i)``, on a unit step."""
    t = np.linspace(0.0, 50.0 * J / K_p + 20.0 * K_p / K_i, 200_001)
    _, y = signal.step(signal.TransferFunction([K_p, K_i], [J, K_p, K_i]), T=t)
    return 100.0 * (float(y.max()) - 1.0)


def test_the_overshoot_comes_from_the_speed_filter_on_the_datasheet_inertia() -> None:
    y1 = GEISS_AXES["Y1"]
    sc = y1.config.speed
    tm = y1.params.two_mass()
    J_eq = tm.J_1 + tm.m_2 * tm.r**2
    # without the 100 Hz speed-measurement low-pass the model is the ideal PI (3.2 %): this
    # also checks the step measurement against an independent reference
    ideal = _pi_on_inertia(J_eq, sc.K_p_w, sc.K_i_w)
    assert ideal == pytest.approx(3.2, abs=0.1)
    unfiltered = _overshoot(with_overrides(y1, {"f_lp": 0.0}), rigid=True)["w_M"]
    assert unfiltered == pytest.approx(ideal, abs=0.5)


def test_on_the_simulink_models_inertia_the_gains_overshoot_a_quarter() -> None:
    # Table C-8's PMSM block carries J = 0.15 kg m^2 (X axis): there Kp 5 / Ki 100 give
    # 23 % as an ideal PI and 25 % in the model (with the 100 Hz filter and the sampling)
    x = GEISS_AXES["X"]
    tm = x.params.two_mass()
    J_eq = tm.J_1 + tm.m_2 * tm.r**2
    heavy = with_overrides(x, {"J_M": x.params.motor.J_M + 0.15 - J_eq})
    sc = x.config.speed
    assert _pi_on_inertia(0.15, sc.K_p_w, sc.K_i_w) == pytest.approx(23.0, abs=0.5)
    # slower loop: a gentler ramp (within the torque limit) and longer to settle
    os = _overshoot(heavy, rigid=True, t_a=0.3, t_s=1.0)["w_M"]
    assert os == pytest.approx(25.0, abs=TOL)
