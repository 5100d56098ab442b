"""The result of a simulation: named arrays in SI, and display columns with units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._kernel import SIGNALS


class SimulationError(RuntimeError):
    """A state of the simulated drive left its physical range (names the time and state)."""


# (signal, linear column, linear scale, rotary column, rotary scale)
_COLUMNS: tuple[tuple[str, str, float, str, float], ...] = (
    ("x_ref", "x_ref_mm", 1e3, "x_ref_deg", math.degrees(1.0)),
    ("x_L", "x_mm", 1e3, "x_deg", math.degrees(1.0)),
    ("x_M", "x_motor_mm", 1e3, "x_motor_deg", math.degrees(1.0)),
    ("e", "following_error_um", 1e6, "following_error_mdeg", 1e3 * math.degrees(1.0)),
    ("v_L", "v_mm_min", 6e4, "v_deg_min", 60.0 * math.degrees(1.0)),
    ("w_M", "w_M_rpm", 60.0 / (2 * math.pi), "w_M_rpm", 60.0 / (2 * math.pi)),
    ("w_ref", "w_ref_rpm", 60.0 / (2 * math.pi), "w_ref_rpm", 60.0 / (2 * math.pi)),
    ("i_d", "i_d_A", 1.0, "i_d_A", 1.0),
    ("i_q", "i_q_A", 1.0, "i_q_A", 1.0),
    ("u_d", "u_d_V", 1.0, "u_d_V", 1.0),
    ("u_q", "u_q_V", 1.0, "u_q_V", 1.0),
    ("tau_M", "tau_M_Nm", 1.0, "tau_M_Nm", 1.0),
    ("tau_ref", "tau_ref_Nm", 1.0, "tau_ref_Nm", 1.0),
    ("F_f", "F_friction_N", 1.0, "tau_friction_Nm", 1.0),
    ("tau_f", "tau_bearing_Nm", 1.0, "tau_bearing_Nm", 1.0),
    ("F_a", "F_axial_N", 1.0, "tau_output_Nm", 1.0),
)


@dataclass(frozen=True)
class SimulationResult:
    """Signals of one run, SI, shape ``(n,)`` per axis.

    ``t`` (s) and ``data[n, n_axes, n_signals]`` with the signal names of
    ``sim_core._kernel.SIGNALS``, each at its ``t`` (states, setpoint and following error
    there; controller outputs as held over the period ending there); :meth:`signal` picks
    one, the properties return the first axis (a single-axis run), :meth:`columns` gives
    display units.
    """

    t: np.ndarray = field(repr=False)
    data: np.ndarray = field(repr=False)
    axes: tuple[str, ...]
    kinds: tuple[str, ...]
    gantry: tuple[str, str] | None = None

    def signal(self, name: str, axis: str | None = None) -> np.ndarray:
        """One signal (SI) of one axis (default: the first)."""
        if name not in SIGNALS:
            raise ValueError(f"unknown signal {name!r}; signals are {', '.join(SIGNALS)}")
        a = 0 if axis is None else self._index(axis)
        return self.data[:, a, SIGNALS.index(name)]

    def _index(self, axis: str) -> int:
        if axis not in self.axes:
            raise ValueError(f"axis {axis!r} not in this result; axes are {self.axes}")
        return self.axes.index(axis)

    @property
    def x_ref(self) -> np.ndarray:
        """Position setpoint at ``t``, m | rad."""
        return self.signal("x_ref")

    @property
    def x_L(self) -> np.ndarray:
        """Load position, m | rad."""
        return self.signal("x_L")

    @property
    def x_M(self) -> np.ndarray:
        """Motor position seen at the load (r theta_M), m | rad."""
        return self.signal("x_M")

    @property
    def e(self) -> np.ndarray:
        """Following error at ``t``: setpoint - measured position (the position loop's
        scale or encoder), m | rad; ``v / kv`` at constant speed without feedforward."""
        return self.signal("e")

    @property
    def w_M(self) -> np.ndarray:
        """Motor speed, rad/s."""
        return self.signal("w_M")

    @property
    def v_L(self) -> np.ndarray:
        """Load speed, m/s | rad/s."""
        return self.signal("v_L")

    @property
    def i_d(self) -> np.ndarray:
        """d current, A (peak)."""
        return self.signal("i_d")

    @property
    def i_q(self) -> np.ndarray:
        """q current, A (peak)."""
        return self.signal("i_q")

    @property
    def tau_M(self) -> np.ndarray:
        """Motor torque, N m."""
        return self.signal("tau_M")

    @property
    def F_f(self) -> np.ndarray:
        """Load-side friction, N | N m."""
        return self.signal("F_f")

    @property
    def F_a(self) -> np.ndarray:
        """Axial nut force (spring + damper of the drive train), N | N m."""
        return self.signal("F_a")

    def columns(self, max_points: int | None = None) -> dict[str, np.ndarray]:
        """Display columns with the unit in the name (``t_s``, ``x_mm``, ``i_q_A``, ...).

        Rotary axes use ``_deg`` / ``_mdeg``. Multi-axis runs prefix each column with the axis
        name (``Y1_x_mm``) and a gantry adds ``skew_um`` (Y1 - Y2 carriage position).
        ``max_points`` decimates by an integer stride, keeping the last sample.
        """
        idx = _stride(self.t.size, max_points)
        cols: dict[str, np.ndarray] = {"t_s": self.t[idx]}
        multi = len(self.axes) > 1
        for a, (name, kind) in enumerate(zip(self.axes, self.kinds, strict=True)):
            for sig, lin, s_lin, rot, s_rot in _COLUMNS:
                col, scale = (lin, s_lin) if kind == "linear" else (rot, s_rot)
                key = f"{name}_{col}" if multi else col
                cols[key] = self.data[idx, a, SIGNALS.index(sig)] * scale
            if self.gantry is not None and name in self.gantry:
                key = f"{name}_F_coupling_N" if multi else "F_coupling_N"
                cols[key] = self.data[idx, a, SIGNALS.index("F_c")]
        if self.gantry is not None and all(g in self.axes for g in self.gantry):
            m, s = (self._index(g) for g in self.gantry)
            x = self.data[idx, :, SIGNALS.index("x_L")]
            cols["skew_um"] = (x[:, m] - x[:, s]) * 1e6
        return cols


def _stride(n: int, max_points: int | None) -> np.ndarray | slice:
    if max_points is None or n <= max_points:
        return slice(None)
    if max_points < 2:
        raise ValueError(f"max_points = {max_points}: must be >= 2")
    step = math.ceil((n - 1) / (max_points - 1))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx
