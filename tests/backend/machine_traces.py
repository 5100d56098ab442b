"""SINUMERIK traces of machines that are not the GEISS, made by the full drive model.

A drive built from a template (:mod:`sim_core.templates`) replays a move list — passes in
both directions at two feeds — and what an 840D sl would record is written in the Operate
trace format as real exports have it: positions in machine coordinates (an offset, negative
values), rotary axes in degrees, servo-rate signals at 2 ms beside IPO-rate signals at 4 ms,
the current as rms, the axis on its own number (``[u1, N]``).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import httpx
import numpy as np

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from sim_core.control import SolverConfig
from sim_core.machines import Axis
from sim_core.profiles import G01Moves
from sim_core.simulation import simulate

T_SERVO = 0.002  # s, servo cycle
T_IPO = 0.004  # s, interpolation cycle (IPO-rate signals beside the servo-rate ones)
DSC = SolverConfig(n_position=SolverConfig().n_speed, T_rec=SolverConfig().n_speed * 62.5e-6)
"""Rates of the replay: the position loop at the speed-controller rate, as an 840D sl with DSC
(dynamic servo control) closes it in the drive. With the NC's 1 kHz loop and no feedforward
the speed setpoint is a staircase the speed PI answers with a torque spike in every cycle, and
a current sampled once per cycle misstates the inertia by ~20 % (a sampling artefact)."""
NOISE_I = 0.03  # A rms, chosen: current measurement noise of a small motor module
ENCODER_STEP = 2.0 * math.pi / 2**22  # rad at the motor, 22-bit encoder (sec. 3.8)


def move_list(x0: float, legs: Sequence[tuple[float, float]], accel: float) -> G01Moves:
    """The legs ``(distance, speed)`` (SI) as G01 moves with exact stop from ``x0``, the
    first starting after 0.3 s at rest."""
    points, x = [], x0
    for distance, v in legs:
        x += distance
        points.append((x, v))
    return G01Moves(tuple(points), accel, x0, 0.3)


def trace_xml(
    model: Axis,
    *,
    axis_number: int,
    x0: float,
    legs: Sequence[tuple[float, float]],
    accel: float,
    seed: int,
    tail_s: float = 0.5,
    modulo: bool = False,
) -> bytes:
    """The trace of ``model`` on a move list, as SINUMERIK XML bytes.

    Signals: set position and the position-loop encoder's position (2 ms, 64 bit; the
    motor encoder always, the direct scale where the drive has one), control deviation
    (2 ms), torque-producing current (2 ms, rms), actual velocity ``aaVactM`` (4 ms).
    ``modulo`` writes a rotary axis's positions modulo 360 deg, as a modulo axis shows.

    The move list drives the model itself (the interpolator gives the feedforward speed in
    step with the set position), not a replay of 2 ms samples, whose finite-difference
    feedforward would lead the set position by half a sample. Each sample is taken at the
    position-controller tick that used it.
    """
    rotary = model.kind == "rotary"
    prof = move_list(x0, legs, accel)
    result = simulate(model, prof, prof.t_end + tail_s, solver=DSC, check_travel=False)
    n_skip = round(T_SERVO / DSC.T_x)
    k = np.arange(n_skip, result.t.size, n_skip)  # ticks k T_x, k >= 1
    t = k * DSC.T_x
    x_ref = prof.sample(t)[0]
    rng = np.random.default_rng(seed)
    r = model.params.two_mass().r
    q = ENCODER_STEP * r  # one encoder step seen at the load
    x_M = np.round(result.x_M[k - 1] / q) * q
    i_q = result.i_q[k - 1] / math.sqrt(2.0) + rng.normal(0.0, NOISE_I, t.size)
    v4 = result.v_L[k - 1][::2]
    name = f"/Nck/!SD/nckServoData{{}} [u1, {axis_number}]"
    wrap = (lambda x: np.mod(x, 2.0 * math.pi)) if modulo else (lambda x: x)
    # The position loop's measuring system: the direct scale (2nd encoder) where the drive
    # has one, else the motor encoder; the control deviation is the one that loop sees.
    enc = model.params.encoder
    q_L = enc.q_L if enc.q_L > 0.0 else 1e-9
    x_L = np.round(result.x_L[k - 1] / q_L) * q_L
    loop, x_loop = ("2nd", x_L) if enc.direct else ("1st", x_M)
    signals = [
        sinumerik_signal(name.format(f"CmdPos{loop}Enc64"), wrap(x_ref), T_SERVO, rotary=rotary),
        sinumerik_signal(name.format("ActPos1stEnc64"), wrap(x_M), T_SERVO, rotary=rotary),
        sinumerik_signal(name.format("CtrlDev64"), x_ref - x_loop, T_SERVO, rotary=rotary),
        sinumerik_signal(name.format("ActCurr32"), i_q, T_SERVO, rotary=rotary),
        sinumerik_signal(f"/Nck/!SEMA/aaVactM [u1, {axis_number}]", v4, T_IPO, rotary=rotary),
    ]
    if enc.direct:
        signals.append(
            sinumerik_signal(name.format("ActPos2ndEnc64"), wrap(x_loop), T_SERVO, rotary=rotary)
        )
    out = io.BytesIO()
    write_sinumerik(out, signals, decimals=7)
    return out.getvalue()


def template_axes(
    linear: Sequence[str], rotary: Sequence[str] = (), drive: str = "ballscrew"
) -> list[dict[str, str]]:
    """Axes of a machine body for ``POST /api/v1/machines``: ``linear`` on the ``drive``
    template, ``rotary`` on ``rotary-direct``."""
    return [{"name": n, "kind": "linear", "drive": drive} for n in linear] + [
        {"name": n, "kind": "rotary", "drive": "rotary-direct"} for n in rotary
    ]


def create_machine(
    client: httpx.Client, name: str, axes: list[dict[str, str]], description: str = ""
) -> None:
    """Create a test machine through the API (a 201, or the test fails with the reply)."""
    body = {"name": name, "axes": axes, "control": "SINUMERIK 840D sl"}
    if description:
        body["description"] = description
    response = client.post("/api/v1/machines", json=body)
    assert response.status_code == 201, response.text
