"""The kernel against a stored reference run (recorded before the plant became step functions).

Each scenario exercises one branch of the plant: two-mass with the screw stiffness following
the nut (X), the coupled gantry with load steps, a rotary axis, the four-mass chain with play,
PWM, Maxwell-slip friction, the rigid body, and the speed-loop excitation with feedforward.
The reference holds, per scenario, axis and signal, four numbers of the recorded trace (sum,
a weighted sum, last value, largest magnitude) and the SHA-256 of the whole ``data`` array.
The numbers must agree to 1e-12 relative; the hash (bit-for-bit) is checked where the
platform and library versions are the ones it was recorded on.

Re-recorded for issue 15: ``x_ref`` and ``e`` are recorded at the record's time instead of
the last position tick (with ``T_rec`` a multiple of the position period, record ``k`` now
holds what record ``k + 1`` held); every other signal is bit-for-bit the same.

Re-record (only after a deliberate change of the model, and say so in the commit):
``.venv/bin/python -m tests.sim_core.test_kernel_equivalence``.
"""

from __future__ import annotations

import hashlib
import json
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

from sim_core import (
    GEISS_AXES,
    GEISS_GANTRY,
    LoadTable,
    Ramp,
    SimulationResult,
    SolverConfig,
    Step,
    Trapezoid,
    simulate,
    with_overrides,
)
from sim_core._arrays import FOUR_MASS, RIGID, SIGNALS, TWO_MASS
from sim_core._pack import pack_axes

REFERENCE = Path(__file__).with_name("kernel_reference.json")
REL = 1e-12


def _x_ramp() -> SimulationResult:
    # two-mass, screw stiffness following the nut (L_S > 0), linear scale closes the loop
    return simulate(GEISS_AXES["X"], Ramp(target=0.35, v=0.3, x0=0.3), 0.2)


def _y_gantry_loads() -> SimulationResult:
    loads = {
        "Y1": [LoadTable.steps((0.03, 0.08), (2.0, -2.0), at="motor")],
        "Y2": [LoadTable((0.0, 0.05, 0.1), (0.0, 300.0, -100.0), at="load")],
    }
    y = [GEISS_AXES["Y1"], GEISS_AXES["Y2"]]
    return simulate(
        y, Trapezoid(0.02, 0.3, 4.0, 0.0, 0.005), 0.15, loads=loads, gantry=GEISS_GANTRY
    )


def _b_rotary() -> SimulationResult:
    b = with_overrides(GEISS_AXES["B"], {"backlash": 2e-5})
    loads = [LoadTable.steps((0.04,), (20.0,), at="load")]
    return simulate(b, Step(0.01, 0.0, 0.002), 0.1, loads=loads)


def _x_four_mass() -> SimulationResult:
    x = with_overrides(GEISS_AXES["X"], {"n_masses": 4, "backlash": 4e-6})
    return simulate(x, Trapezoid(0.33, 0.3, 4.0, 0.3, 0.002), 0.1)


def _x_pwm() -> SimulationResult:
    return simulate(
        GEISS_AXES["X"],
        Trapezoid(0.301, 0.2, 4.0, 0.3, 0.001),
        0.01,
        solver=SolverConfig(pwm=True, T_rec=62.5e-6 * 4),
    )


def _z_gms_reversal() -> SimulationResult:
    z = with_overrides(GEISS_AXES["Z"], {"n_gms": 4})
    x = with_overrides(GEISS_AXES["X"], {"n_gms": 2, "n_masses": 4})
    prof = {"Z": Ramp(0.1, 0.05, 0.1 + 0.004), "X": Ramp(0.3, 0.05, 0.3 + 0.003)}
    return simulate([z, x], prof, 0.12)


def _rigid_with_gms() -> SimulationResult:
    x = with_overrides(GEISS_AXES["X"], {"n_gms": 3})
    c = GEISS_AXES["C"]
    prof = {"X": Trapezoid(0.32, 0.2, 4.0, 0.3, 0.0), "C": Trapezoid(0.2, 2.0, 20.0, 0.0, 0.0)}
    return simulate([x, c], prof, 0.1, rigid=True)


def _c_excitation_feedforward() -> SimulationResult:
    c = with_overrides(GEISS_AXES["C"], {"speed_feedforward": 1, "torque_feedforward": 1})
    exc = 0.5 * np.sin(np.arange(800) * 0.05)
    return simulate(c, Trapezoid(0.1, 2.0, 20.0, 0.0, 0.001), 0.08, excitation=exc)


SCENARIOS: dict[str, Callable[[], SimulationResult]] = {
    "x_ramp": _x_ramp,
    "y_gantry_loads": _y_gantry_loads,
    "b_rotary": _b_rotary,
    "x_four_mass": _x_four_mass,
    "x_pwm": _x_pwm,
    "z_gms_reversal": _z_gms_reversal,
    "rigid_with_gms": _rigid_with_gms,
    "c_excitation_feedforward": _c_excitation_feedforward,
}


def _summary(data: np.ndarray) -> np.ndarray:
    """Per axis and signal: sum, weighted sum, last value, max |x| (shape (n_axes, N_SIG, 4))."""
    w = np.sin(0.37 * np.arange(data.shape[0]) + 0.1)[:, None, None]
    return np.stack(
        [data.sum(0), (w * data).sum(0), data[-1], np.abs(data).max(0)], axis=-1
    ).astype(float)


def _platform() -> dict[str, str]:
    return {
        "machine": platform.machine(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }


def _record() -> dict[str, Any]:
    ref: dict[str, Any] = {"platform": _platform(), "signals": list(SIGNALS), "scenarios": {}}
    for name, run in SCENARIOS.items():
        r = run()
        ref["scenarios"][name] = {
            "shape": list(r.data.shape),
            "sha256": hashlib.sha256(np.ascontiguousarray(r.data).tobytes()).hexdigest(),
            "summary": _summary(r.data).tolist(),
        }
    return ref


@pytest.fixture(scope="module")
def reference() -> dict[str, Any]:
    return json.loads(REFERENCE.read_text())


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    return {name: run() for name, run in SCENARIOS.items()}


def test_reference_covers_the_signals(reference: dict[str, Any]) -> None:
    assert reference["signals"] == list(SIGNALS)
    assert set(reference["scenarios"]) == set(SCENARIOS)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_kernel_reproduces_the_reference(
    name: str, reference: dict[str, Any], runs: dict[str, SimulationResult]
) -> None:
    ref = reference["scenarios"][name]
    data = runs[name].data
    assert list(data.shape) == ref["shape"]
    got = _summary(data)
    want = np.asarray(ref["summary"])
    # 1e-12 of the signal's own magnitude (sums: of its largest value times the records)
    scale = want[..., 3:4] * np.array([data.shape[0], data.shape[0], 1.0, 1.0])
    bad = np.abs(got - want) > REL * scale + 1e-300
    assert not bad.any(), [
        (a, SIGNALS[s], k, float(got[a, s, k]), float(want[a, s, k]))
        for a, s, k in zip(*np.nonzero(bad), strict=True)
    ][:10]
    assert np.abs(want[..., 3]).max() > 0.0  # the scenario did something


def test_kernel_is_bit_for_bit_on_the_recording_platform(
    reference: dict[str, Any], runs: dict[str, SimulationResult]
) -> None:
    if reference["platform"] != _platform():
        pytest.skip(f"reference recorded on {reference['platform']}, here {_platform()}")
    if numba.config.DISABLE_JIT:
        pytest.skip("NUMBA_DISABLE_JIT: Python's math (PWM sin/cos) differs in the last bit")
    for name, r in runs.items():
        sha = hashlib.sha256(np.ascontiguousarray(r.data).tobytes()).hexdigest()
        assert sha == reference["scenarios"][name]["sha256"], name


def test_the_summary_can_fail(runs: dict[str, SimulationResult]) -> None:
    """A change far below the tests' tolerances elsewhere (1e-9 relative, one record of one
    signal) still moves the summary beyond 1e-12."""
    data = runs["x_ramp"].data.copy()
    before = _summary(data)
    data[len(data) // 2, 0, SIGNALS.index("F_a")] *= 1.0 + 1e-9
    scale = before[..., 3:4] * np.array([data.shape[0], data.shape[0], 1.0, 1.0])
    assert (np.abs(_summary(data) - before) > REL * scale).any()


def test_each_axis_gets_its_mechanics_code_and_the_gantry_its_coupling() -> None:
    axes = [
        GEISS_AXES["Y1"],
        with_overrides(GEISS_AXES["Y2"], {"n_masses": 4}),
        GEISS_AXES["B"],
    ]
    P = pack_axes(axes, SolverConfig(), GEISS_GANTRY, ("Y1", "Y2"), rigid=False)
    assert P.train.kind.tolist() == [TWO_MASS, FOUR_MASS, TWO_MASS]
    assert P.coupling.partner.tolist() == [1, 0, -1]
    assert P.coupling.pos_src.tolist() == [0, 0, 2]  # the master's scale closes both loops
    # the four-mass chain lumps to the two-mass model: same motor + load inertia at the motor
    J_chain = P.train.J_1[1] + (P.train.m_ch2[1] + P.train.m_ch3[1]) * P.train.r[1] ** 2
    J_two = GEISS_AXES["Y2"].params.two_mass().J_1
    assert abs(J_chain - J_two) < 1e-12 * J_two
    rigid = pack_axes(axes, SolverConfig(), None, ("Y1", "Y2"), rigid=True)
    assert rigid.train.kind.tolist() == [RIGID] * 3
    assert rigid.coupling.partner.tolist() == [-1] * 3


if __name__ == "__main__":
    REFERENCE.write_text(json.dumps(_record(), separators=(",", ":")) + "\n")
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)")
