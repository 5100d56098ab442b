"""Any valid parameter set either simulates to finite signals or raises a named error."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_core import GEISS_AXES, SimulationError, Trapezoid, simulate, with_overrides

scales = st.floats(0.2, 5.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(["X", "Y1", "Z"]),
    st.fixed_dictionaries(
        {
            "kv": scales,
            "K_p_w": scales,
            "K_i_w": scales,
            "m_L": scales,
            "F_c": scales,
            "k_S": scales,
            "alpha_c": scales,
        }
    ),
    st.booleans(),
    st.integers(0, 4),
)
def test_random_valid_parameters_never_give_silent_nan(name, factors, ff, n_gms) -> None:
    base = GEISS_AXES[name]
    current = {
        "kv": base.config.position.kv,
        "K_p_w": base.config.speed.K_p_w,
        "K_i_w": base.config.speed.K_i_w,
        "m_L": base.params.train.m_L,
        "F_c": base.params.friction.F_c,
        "k_S": base.params.train.k_S,  # type: ignore[union-attr]
        "alpha_c": base.config.current.alpha_c,
    }
    ov = {k: current[k] * f for k, f in factors.items()}
    ov["F_s"] = 1.3 * ov["F_c"]
    axis = with_overrides(base, {**ov, "speed_feedforward": int(ff), "n_gms": n_gms})
    try:
        r = simulate(axis, Trapezoid(0.02, 0.3, 3.0, 0.0, 0.005), 0.15)
    except SimulationError as exc:
        assert "diverged at t =" in str(exc)
        return
    assert np.all(np.isfinite(r.data))
