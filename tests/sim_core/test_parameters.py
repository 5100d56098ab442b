"""Parameter records, presets, flat names, overrides and result columns."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import sim_core
from sim_core import GEISS_AXES, SimulationError, Step, parameter_names, run_scenario, simulate
from sim_core.control import SpeedControlConfig, kv_from_siemens, kv_to_siemens
from sim_core.machines import AXIS_CHOICES, MOTOR_1FK7083, RPM
from sim_core.pmsm import PMSMParams
from sim_core.scenarios import PROFILES


def test_kv_unit_conversion_eq_4_4() -> None:
    assert kv_from_siemens(1.0) == pytest.approx(16.6667, rel=1e-5)
    assert kv_to_siemens(kv_from_siemens(2.5)) == pytest.approx(2.5, rel=1e-12)


def test_1fk7_flux_matches_k_T_and_k_E() -> None:
    m = MOTOR_1FK7083
    assert m.p == 4
    k_T_rms = m.k_T * math.sqrt(2.0)  # N m per A rms
    assert k_T_rms == pytest.approx(1.52, rel=1e-9)
    # back-EMF line-line rms at 1000 rpm vs k_E = 97 V (Table C-3): within 6 %
    u_ll_rms = m.psi_f * m.p * 1000 * RPM * math.sqrt(3.0) / math.sqrt(2.0)
    assert u_ll_rms == pytest.approx(97.0, rel=0.06)


def test_seed_choices_recorded_in_presets() -> None:
    y1 = GEISS_AXES["Y1"]
    assert y1.params.train.lead == 0.032
    assert y1.params.train.i_belt == 1.5
    assert y1.x_max - y1.x_min == pytest.approx(1.502)
    assert GEISS_AXES["X"].x_max == pytest.approx(2.450)
    assert GEISS_AXES["Z"].x_max == pytest.approx(0.700)
    assert {a.kind for a in GEISS_AXES.values()} == {"linear", "rotary"}
    assert GEISS_AXES["Y1"].role == "gantry master" and GEISS_AXES["Y2"].role == "gantry slave"
    # 50 m/min on a 32 mm lead through 1.5 gives 2344 rpm at the motor, below n_N = 3000 rpm
    w = (50.0 / 60.0) / y1.params.two_mass().r
    assert w / RPM == pytest.approx(2343.75, rel=1e-9)


def test_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"PMSMParams\.R_s = -1"):
        dataclasses.replace(MOTOR_1FK7083, R_s=-1.0)
    with pytest.raises(ValueError, match=r"PMSMParams\.p"):
        PMSMParams(0.4, 6e-3, 6e-3, 0.18, 0, 1e-3, 20.0, 600.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="K_p_w"):
        SpeedControlConfig(K_p_w=0.0, K_i_w=1.0, tau_max=1.0)


def test_parameter_names_and_overrides() -> None:
    names = parameter_names("X")
    assert names["kv"][1] == "1/s"
    assert names["kv"][0] == pytest.approx(25.0, rel=1e-3)
    assert names["speed_feedforward"][0] == 0.0
    for ax in AXIS_CHOICES:
        assert "kv" in parameter_names(ax)
    assert "k_beam" in parameter_names("Y")
    with pytest.raises(ValueError, match=r"unknown parameter 'kvv'.*valid names: .*kv"):
        run_scenario("X", "step", overrides={"kvv": 1.0})
    with pytest.raises(ValueError, match="speed_feedforward"):
        run_scenario("X", "step", overrides={"speed_feedforward": 2.0})
    with pytest.raises(ValueError, match="R_s"):
        run_scenario("X", "step", overrides={"R_s": -1.0})


def test_flat_names_are_unique() -> None:
    """A flat name must reach exactly one field, or an override would be ambiguous."""
    from sim_core.parameters import _axis_leaves

    def walk(obj: object, seen: dict[str, int]) -> dict[str, int]:
        for f in dataclasses.fields(obj):  # type: ignore[arg-type]
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                walk(v, seen)
            elif "unit" in f.metadata:
                seen[f.name] = seen.get(f.name, 0) + 1
        return seen

    for ax in GEISS_AXES.values():
        seen = walk(ax.config, walk(ax.params, {}))
        assert all(c == 1 for c in seen.values()), seen
        assert set(seen) == set(_axis_leaves(ax))


@pytest.mark.parametrize("axis", AXIS_CHOICES)
@pytest.mark.parametrize("profile", PROFILES)
def test_every_scenario_runs_and_settles_near_its_setpoint(axis: str, profile: str) -> None:
    r = run_scenario(axis, profile)
    cols = r.columns(max_points=500)
    assert len(cols["t_s"]) <= 500
    assert all(np.all(np.isfinite(v)) for v in cols.values())
    rot = axis in ("B", "C")
    key = "following_error_mdeg" if rot else "following_error_um"
    key = f"Y1_{key}" if axis == "Y" else key
    assert key in cols
    # the final error is small against the move (ends at the setpoint, or on the way back)
    span = np.ptp(r.x_ref)
    assert abs(r.x_ref[-1] - r.x_L[-1]) < 0.02 * span


def test_columns_carry_units() -> None:
    r = run_scenario("X", "trapezoid", target=0.2, speed=20000 / 60e3)
    cols = r.columns()
    for key in (
        "t_s",
        "x_ref_mm",
        "x_mm",
        "x_motor_mm",
        "following_error_um",
        "w_M_rpm",
        "i_d_A",
        "i_q_A",
        "tau_M_Nm",
        "F_friction_N",
        "F_axial_N",
    ):
        assert key in cols
    assert cols["x_ref_mm"][-1] == pytest.approx(200.0)
    # steady following error v / kv = (20 m/min) / (25 1/s) = 13.33 mm
    assert np.max(cols["following_error_um"]) == pytest.approx(20.0 / 60.0 / 25.0 * 1e6, rel=0.01)
    rot = run_scenario("B", "step").columns()
    assert "x_deg" in rot and "following_error_mdeg" in rot
    gantry = run_scenario("Y", "step").columns()
    assert "skew_um" in gantry and "Y2_i_q_A" in gantry


def test_target_outside_travel_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the travel"):
        run_scenario("Z", "trapezoid", target=0.9)
    with pytest.raises(ValueError, match="unknown axis"):
        run_scenario("Q", "step")
    with pytest.raises(ValueError, match="unknown profile"):
        run_scenario("X", "spiral")


def test_divergence_names_time_and_state() -> None:
    # a current-loop bandwidth far beyond the 16 kHz sampling makes the current loop unstable;
    # an unlimited DC link removes the voltage saturation that would bound it
    with pytest.raises(SimulationError, match=r"axis X: state i_[dq] diverged at t = \d"):
        run_scenario("X", "step", overrides={"alpha_c": 2 * math.pi * 20e3, "u_dc": 1e9})


def test_public_api_listed() -> None:
    for name in (
        "simulate",
        "run_scenario",
        "warm_up",
        "parameter_names",
        "SimulationResult",
        "GEISS_AXES",
    ):
        assert name in sim_core.__all__
        assert hasattr(sim_core, name)


def test_sampled_setpoint_with_start_position() -> None:
    from sim_core import Sampled

    t = np.linspace(0.0, 0.6, 61)
    x = 0.3 + 0.05 * np.clip(t - 0.1, 0.0, 0.3) / 0.3
    r = simulate(GEISS_AXES["Y1"], Sampled(t, x), 1.0, x_start=0.3)
    assert r.x_L[0] == pytest.approx(0.3, abs=1e-5)
    assert r.x_L[-1] == pytest.approx(0.35, abs=5e-6)
    with pytest.raises(ValueError, match="strictly increasing"):
        Sampled(np.array([0.0, 0.0]), np.array([0.0, 1.0]))
    # the step must fit in the travel
    with pytest.raises(ValueError):
        simulate(GEISS_AXES["Y1"], Step(2.0), 0.1)


def test_simulate_refuses_bad_inputs_by_name() -> None:
    ax = GEISS_AXES["X"]
    with pytest.raises(ValueError, match="not a profile"):
        simulate(ax, "step", 0.1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="duration_s"):
        simulate(ax, Step(0.001), 0.0)
    with pytest.raises(ValueError, match="excitation: must be finite"):
        simulate(ax, Step(0.001), 0.01, excitation=np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="no profile for axes"):
        simulate([ax, GEISS_AXES["Z"]], {"X": Step(0.001)}, 0.01)
    with pytest.raises(ValueError, match="gantry"):
        simulate(ax, Step(0.001), 0.01, gantry=sim_core.GEISS_GANTRY)
    with pytest.raises(ValueError, match="more than one LoadTable"):
        from sim_core import LoadTable

        tab = LoadTable((0.0,), (1.0,), "load")
        simulate(ax, Step(0.001), 0.01, loads=[tab, tab])


def test_replaying_a_recorded_setpoint_reproduces_the_run() -> None:
    """A trace's set position, replayed as a Sampled setpoint, drives the same motion."""
    from sim_core import Sampled, Trapezoid

    prof = Trapezoid(0.4, 0.5, 2.0, 0.1, 0.01)
    ref = simulate(GEISS_AXES["Y1"], prof, 1.5)
    t = np.r_[0.0, ref.t]
    trace = Sampled(t, prof.sample(t)[0])  # what a servo trace at 1 ms records
    rep = simulate(GEISS_AXES["Y1"], trace, 1.5, x_start=0.1)
    assert np.max(np.abs(rep.x_L - ref.x_L)) < 0.01 * np.max(np.abs(ref.e))
    assert np.max(np.abs(rep.e - ref.e)) < 0.01 * np.max(np.abs(ref.e))


def test_rotary_axes_hold_their_output_load_torques() -> None:
    """B and C under the thesis's 5 and 10 N m output loads (sec. 4.9.1): the integral speed
    controller removes the steady position error."""
    from sim_core import LoadTable

    for name, load in (("B", 5.0), ("C", 10.0)):
        tab = LoadTable.steps((0.2,), (load,), at="load")
        r = simulate(GEISS_AXES[name], Step(0.1, 0.0, 0.0), 1.5, loads=[tab])
        dip = np.max(np.abs(r.e[(r.t > 0.2) & (r.t < 0.4)]))
        assert dip > 1e-6  # the load is felt (so the next check could fail)
        assert abs(r.x_ref[-1] - r.x_L[-1]) < 1e-3 * 0.1 + load / GEISS_AXES[name].params.train.k_g
