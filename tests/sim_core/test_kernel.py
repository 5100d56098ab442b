"""The jitted kernel against its own plain-Python version (``.py_func``)."""

from __future__ import annotations

import numpy as np

from sim_core import (
    GEISS_AXES,
    GEISS_GANTRY,
    LoadTable,
    SolverConfig,
    Step,
    Trapezoid,
    simulate,
    with_overrides,
)


def _both(**kw):
    jit = simulate(**kw)
    py = simulate(**kw, py_func=True)
    return jit, py


def test_jit_and_python_agree_on_gantry_with_loads_and_rotary() -> None:
    axes = [
        with_overrides(GEISS_AXES["Y1"], {"n_gms": 3}),
        with_overrides(
            GEISS_AXES["Y2"], {"backlash": 5e-6, "torque_feedforward": 1, "n_masses": 4}
        ),
        with_overrides(GEISS_AXES["B"], {"speed_feedforward": 1}),
    ]
    setpoints = {
        "Y1": Trapezoid(0.002, 0.2, 4.0, 0.0, 0.001),
        "Y2": Trapezoid(0.002, 0.2, 4.0, 0.0, 0.001),
        "B": Step(0.01, 0.0, 0.002),
    }
    loads = {
        "Y1": [LoadTable.steps((0.01,), (2.0,), at="motor")],
        "B": [LoadTable((0.0, 0.03), (0.0, 5.0), at="load")],
    }
    exc = np.sin(np.arange(400) * 0.3)
    jit, py = _both(
        axes=axes,
        setpoint=setpoints,
        duration_s=0.03,
        loads=loads,
        gantry=GEISS_GANTRY,
        excitation=exc,
        solver=SolverConfig(T_rec=62.5e-6 * 4),
    )
    assert np.max(np.abs(jit.signal("i_q", "Y1"))) > 1.0  # something happened
    np.testing.assert_allclose(jit.data, py.data, rtol=1e-9, atol=1e-12)


def test_jit_and_python_agree_with_pwm() -> None:
    jit, py = _both(
        axes=GEISS_AXES["X"],
        setpoint=Trapezoid(0.001, 0.2, 4.0, 0.0, 0.001),
        duration_s=0.005,
        solver=SolverConfig(pwm=True, T_rec=62.5e-6),
    )
    np.testing.assert_allclose(jit.data, py.data, rtol=1e-9, atol=1e-12)
