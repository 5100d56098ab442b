"""The GEISS 5-axis gantry mill: one preset per axis, with the source of every value.

Sources: thesis App. C tables (C-3 motor 1FK7083-5AF71, C-4 Rexroth FAR unit, C-5 Harmonic
Drive FHA-32C-50 / FHA-40C-50, C-8/C-9 Simulink blocks), sec. 4.3 (travels), SPEC.md sec. 1.

Seed inconsistencies and how they are resolved (see the values below):

* flux linkage: Simulink tables say 0.175 Wb, ``k_T = 1.5 p psi_f`` with k_T = 1.52 N m/A read
  as per *peak* ampere would give 0.253 Wb. Siemens rates k_T per A rms, and the dq model here
  is amplitude-invariant (i_q is a peak current), so ``psi_f = k_T / (1.5 sqrt(2) p)`` = 0.179
  Wb. Cross-check with k_E = 97 V/1000 rpm (line-line rms): 0.179 Wb gives 92 V, 0.253 Wb
  would give 130 V; 0.179 Wb also matches the Simulink 0.175 Wb.
* pole pairs: "pole pairs 8" in Table C-8 is the 1FK7's number of poles (2p = 8, Table C-3): p = 4.
* lead: "screw lead 271.5 m" (Table C-8) is not a lead; the FAR size 32x32 has a 32 mm lead.
* belt ratio: 1:1.5 in sec. 3.6.1 / Table C-8 vs i_RV = 1 in Table C-4 (catalogue default);
  1.5 is what the machine has: 50 m/min / 32 mm = 1563 rpm nut x 1.5 = 2344 rpm motor < n_N.
* gantry travel: 1410 mm (Table C-9) vs 1502 mm measured on the machine (sec. 4.3): 1502 mm.
* speed PI: Table C-9's Kp 5 N m s/rad, Ki 100 N m/rad are the Simulink speed block's, on a
  PMSM block with J = 0.15 kg m^2 (Table C-8): 25 % overshoot on a speed step there. On the
  datasheet inertias here (J_eq 0.005..0.010 kg m^2) with the 100 Hz speed filter: 32..65 %
  rigid, 62..81 % at the load (CONFIG_LINEAR), against sec. 4.4.2's "well damped" tuning (no
  symmetric optimum or overshoot figure is stated). Kept as printed: not a transcription error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from ._fields import param, positive, require
from .control import (
    AxisConfig,
    CurrentControlConfig,
    PositionControlConfig,
    SpeedControlConfig,
    kv_from_siemens,
)
from .friction import BearingParams, GMSParams, GuidewayParams, StribeckParams
from .mechanics import (
    LinearTrainParams,
    RotaryTrainParams,
    TwoMass,
    reduce_linear,
    reduce_rotary,
    screw_axial_stiffness,
)
from .pmsm import InverterParams, PMSMParams, psi_f_from_k_T

RPM = 2.0 * math.pi / 60.0
"""1 rpm in rad/s."""


@dataclass(frozen=True)
class EncoderParams:
    """Position measurement: motor encoder and (linear axes) the linear scale."""

    q_M: float = param("rad", "motor-encoder resolution, 0 = ideal")
    q_L: float = param("m", "linear-scale resolution, 0 = ideal")
    direct: bool = param("0/1", "position loop closed on the linear scale (else motor encoder)")

    def __post_init__(self) -> None:
        require(self.q_M >= 0.0, self, "q_M", ">= 0")
        require(self.q_L >= 0.0, self, "q_L", ">= 0")


@dataclass(frozen=True)
class AxisParams:
    """What one feed drive is: motor, converter, drive train, friction, encoders."""

    motor: PMSMParams
    inverter: InverterParams
    train: LinearTrainParams | RotaryTrainParams
    friction: StribeckParams
    bearing: BearingParams
    guideway: GuidewayParams | None
    encoder: EncoderParams
    gms: GMSParams = dataclasses.field(default_factory=GMSParams)  # n_gms = 0: Stribeck only

    def two_mass(self, x_L: float | None = None) -> TwoMass:
        """The reduced two-mass model the kernel integrates (eq. 3-65/3-66); stiffness at
        mid-span, or at carriage position ``x_L`` (m) when the screw stiffness varies."""
        if isinstance(self.train, LinearTrainParams):
            return reduce_linear(self.train, self.motor.J_M, x_L)
        return reduce_rotary(self.train, self.motor.J_M)


@dataclass(frozen=True)
class GantryParams:
    """The beam joining Y1 and Y2 (sec. 4.3): a stiff spring between the two carriages."""

    k_beam: float = param("N/m", "beam stiffness between the two carriages")
    D_beam: float = param("-", "relative damping of the beam mode")

    def __post_init__(self) -> None:
        positive(self, "k_beam")
        require(self.D_beam >= 0.0, self, "D_beam", ">= 0")


@dataclass(frozen=True)
class Axis:
    """One axis of the machine: physics, control, and where it sits on the machine."""

    name: str
    kind: Literal["linear", "rotary"]
    role: str
    x_min: float  # m | rad
    x_max: float  # m | rad
    params: AxisParams
    config: AxisConfig

    def __post_init__(self) -> None:
        require(self.kind in ("linear", "rotary"), self, "kind", "'linear' or 'rotary'")
        require(self.x_max > self.x_min, self, "x_max", f"> x_min = {self.x_min}")

    @property
    def unit(self) -> str:
        return "m" if self.kind == "linear" else "rad"

    def replace(self, **changes: Any) -> Axis:
        return dataclasses.replace(self, **changes)


# ---- shared records ---------------------------------------------------------------------

MOTOR_1FK7083 = PMSMParams(
    R_s=0.4,  # ohm, Table C-3 (R_ph at 20 degC)
    L_d=6.0e-3,  # H, Table C-3 rotating-field inductance; round rotor -> L_d = L_q
    L_q=6.0e-3,  # H, as L_d (T_el = L / R = 15 ms, Table C-3)
    psi_f=psi_f_from_k_T(1.52, 4),  # 0.179 Wb from k_T 1.52 Nm/A_rms, p = 4 (module docstring)
    p=4,  # Table C-3: 2p = 8 poles
    J_M=27.3e-4,  # kg m^2, Table C-3 without brake
    i_max=18.0 * math.sqrt(2.0),  # A peak: double motor module 2 x 18 A rms (Table C-2) < 37 A
    w_max=6000.0 * RPM,  # Table C-3 n_max (mechanical)
)
MOTOR_1FK7083_BRAKE = dataclasses.replace(MOTOR_1FK7083, J_M=35.9e-4)  # Table C-3 with brake

INVERTER_S120 = InverterParams(
    u_dc=600.0,  # V, chosen: regulated DC link of an S120 active line module on 400 V mains
)

# Harmonic Drive FHA actuators (Table C-5): phase values from the line-line data, R/2, L/2.
MOTOR_FHA32 = PMSMParams(
    R_s=7.8 / 2.0,
    L_d=9.9e-3 / 2.0,
    L_q=9.9e-3 / 2.0,
    psi_f=psi_f_from_k_T(1.11, 6),  # motor k_T 1.11 Nm/A_rms, 6 pole pairs
    p=6,
    J_M=7.5e-4,  # kg m^2 at the motor, without brake
    i_max=6.0 * math.sqrt(2.0),  # 6.0 A rms maximum current
    w_max=4000.0 * RPM,  # max motor speed (80 rpm output x 50)
)
MOTOR_FHA40 = PMSMParams(
    R_s=5.6 / 2.0,
    L_d=11.1e-3 / 2.0,
    L_q=11.1e-3 / 2.0,
    psi_f=psi_f_from_k_T(1.33, 6),
    p=6,
    J_M=20e-4,
    i_max=8.9 * math.sqrt(2.0),
    w_max=3500.0 * RPM,
)

LEAD = 0.032  # m, FAR 32x32 (Table C-4: size 32x32); "271.5 m" in Table C-8 is not a lead
D_CORE = 0.028  # m, chosen: 32 mm screw minus one 3.969 mm ball (Table C-4 "Rx3.969")


def _linear_train(m_L: float, J_nut: float, L_S: float) -> LinearTrainParams:
    return LinearTrainParams(
        i_belt=1.5,  # sec. 3.6.1 / Table C-8 (module docstring)
        EA_belt=5.0e5,  # N, chosen: steel-cord timing belt ~32 mm wide
        l_belt=0.15,  # m, chosen: tight span of the side drive (FAR W_2 / L_E geometry)
        d_w1=0.064,  # m, chosen: motor pulley; the nut pulley is 1.5 x larger
        lead=LEAD,
        k_S=screw_axial_stiffness(D_CORE, L_S),  # N/m, fixed-fixed screw at mid-span
        L_S=L_S,  # k_S varies with the nut position along the clamped screw
        x_S0=0.3,  # m: travel centred on the screw (0.3 m at each end, see L_S below)
        k_Mn=600e6,  # N/m, chosen: order of a preloaded 32 mm nut (not given in the thesis)
        J_nut=J_nut,
        m_L=m_L,
        D=0.05,  # chosen: typical relative damping of a ballscrew feed drive
        backlash=0.0,  # preloaded nut
    )


def _stribeck(F_c: float) -> StribeckParams:
    return StribeckParams(
        F_c=F_c,
        F_s=1.3 * F_c,  # chosen: breakaway 30 % above Coulomb
        v_s=1e-3,  # m/s, Table C-8 linear velocity threshold 0.001 m/s
        delta=2.0,  # chosen: Gaussian Stribeck curve
        sigma=200.0,  # N s/m, chosen: lubricated nut + seals
        v_eps=1e-4,  # m/s, chosen sticking band (0.1 mm/s); friction is implicit so any is stable
    )


def _guideway(m_L: float) -> GuidewayParams:
    return GuidewayParams(
        F_gw0=20.0,  # N, chosen: 4 blocks with seals
        mu_gw=0.003,  # chosen: rolling profile rail
        F_R=m_L * 9.81,  # N, weight on the blocks
        F_Lat=0.0,
        X_gw=1.0,
        Y_gw=1.0,
        c_gw=50.0,  # N s/m, chosen
    )


BEARING_FAR = BearingParams(
    T_f=0.05,  # N m at the motor, chosen: motor + FAR support bearings without load
    k_Td=2.0e-5,  # N m/N, chosen: load-dependent bearing torque (eq. 3-50)
    B_M=1e-4,  # N m s/rad, chosen
    w_eps=0.05,  # rad/s, chosen sticking band
)

ENCODER_LINEAR = EncoderParams(
    q_M=2.0 * math.pi / 2**22,  # 22-bit motor encoder (sec. 3.8)
    q_L=1e-8,  # m, chosen 10 nm: order of the Heidenhain LC 183 measuring step
    direct=True,  # linear scale closes the position loop (sec. 4.4)
)
ENCODER_ROTARY = EncoderParams(
    q_M=2.0 * math.pi / 2**22,  # 22-bit motor encoder, the only one on B and C (sec. 4.1)
    q_L=0.0,
    direct=False,
)

CONFIG_LINEAR = AxisConfig(
    current=CurrentControlConfig(),
    speed=SpeedControlConfig(
        # speed-step overshoot, rigid w_M / two-mass v_L: X 65/72 %, Y1 32/81 %, Z 49/62 %
        # (test_speed_loop_presets; Y1 unfiltered 3 %, the ideal PI); see the module docstring
        K_p_w=5.0,  # N m s/rad, Table C-9
        K_i_w=100.0,  # N m/rad, Table C-9
        tau_max=17.8,  # N m, Table C-9 (= 1.52 Nm/A x 11.7 A rms, within the module rating)
        # Table C-9 has a +-1000 rpm/s ramp for the Simulink speed block; with the NC's position
        # loop in front the ramp-function generator is not in the path, so it is off here.
        ramp_rpm_s=math.inf,
        f_lp=100.0,  # Hz, Table C-9
    ),
    position=PositionControlConfig(kv=kv_from_siemens(1.5)),  # chosen: 1.5 (m/min)/mm = 25 1/s
)


def _rotary_config(J_total: float, tau_max: float) -> AxisConfig:
    alpha_w = 300.0  # rad/s, chosen speed-loop bandwidth: Table C-9 gains are for the 1FK7 axes
    return AxisConfig(
        current=CurrentControlConfig(),
        speed=SpeedControlConfig(
            K_p_w=alpha_w * J_total, K_i_w=alpha_w * J_total * 20.0, tau_max=tau_max
        ),
        position=PositionControlConfig(kv=kv_from_siemens(1.5)),
    )


def _linear_axis(
    name: str,
    role: str,
    travel: float,
    m_L: float,
    J_nut: float,
    L_S: float,
    F_c: float,
    motor: PMSMParams = MOTOR_1FK7083,
) -> Axis:
    params = AxisParams(
        motor=motor,
        inverter=INVERTER_S120,
        train=_linear_train(m_L, J_nut, L_S),
        friction=_stribeck(F_c),
        bearing=BEARING_FAR,
        guideway=_guideway(m_L),
        encoder=ENCODER_LINEAR,
    )
    return Axis(name, "linear", role, 0.0, travel, params, CONFIG_LINEAR)


def _rotary_axis(
    name: str,
    role: str,
    x_min: float,
    x_max: float,
    motor: PMSMParams,
    k_g: float,
    J_L: float,
    tau_out_max: float,
    i_noload: float,
    k_T_rms: float,
) -> Axis:
    train = RotaryTrainParams(i_g=50.0, k_g=k_g, J_L=J_L, D=0.05, backlash=0.0)
    params = AxisParams(
        motor=motor,
        inverter=INVERTER_S120,
        train=train,
        friction=StribeckParams(
            F_c=0.5,
            F_s=0.7,
            v_s=0.01,
            delta=2.0,
            sigma=1.0,
            v_eps=1e-3,  # chosen: table bearing
        ),
        bearing=BearingParams(
            T_f=k_T_rms * i_noload,  # N m: Table C-5 no-load current x k_T (gear + bearings)
            k_Td=0.0,
            B_M=1e-4,
            w_eps=0.5,  # rad/s at the motor, chosen
        ),
        guideway=None,
        encoder=ENCODER_ROTARY,
    )
    J_total = motor.J_M + J_L / 50.0**2
    # torque limit at the motor: output max torque / ratio (Table C-5)
    return Axis(
        name, "rotary", role, x_min, x_max, params, _rotary_config(J_total, tau_out_max / 50.0)
    )


# Travels: sec. 4.3 (X 2450 mm, Y 1502 mm, Z 700 mm). Screw lengths: travel + 0.6 m, chosen
# (nut length, end bearings, overtravel). Loads: Table C-8/C-9 (X 8 kg / 0.0058 kg m^2,
# Y 50 kg / 0.008, Z 30 kg / 0.007; gantry 500 kg shared by Y1 and Y2).
# Coulomb friction F_c: chosen (the thesis has no measured value; roughly nut preload drag +
# seals, larger for the heavy gantry sides); a calibration on a healthy trace replaces it.
# Table C-8's "friction coefficient 0.08" belongs to Simscape's constant-efficiency lead-screw
# block (a sliding screw): read as a ballscrew it would mean an efficiency of 0.78 at a 15 deg
# lead angle, far below a ballscrew's 0.9+, so it is not used; the load-dependent loss is
# the bearing term k_Td (eq. 3-50). Z has no weight force (the thesis model has none); add
# one as a LoadTable at the load if the column is not counterbalanced.
X = _linear_axis("X", "carriage on the beam", 2.450, 8.0, 0.0058, 2.450 + 0.6, F_c=40.0)
Y1 = _linear_axis("Y1", "gantry master", 1.502, 50.0 + 250.0, 0.008, 1.502 + 0.6, F_c=150.0)
Y2 = _linear_axis("Y2", "gantry slave", 1.502, 50.0 + 250.0, 0.008, 1.502 + 0.6, F_c=150.0)
Z = _linear_axis(
    "Z",
    "column (vertical)",
    0.700,
    30.0,
    0.007,
    0.700 + 0.6,
    F_c=60.0,
    motor=MOTOR_1FK7083_BRAKE,  # vertical axis: the brake version (Table C-3 with brake)
)
# B/C: the thesis gives no angular limits. B +-100 deg chosen (a fork head tilts about +-100
# deg); C +-360 deg chosen (cable-limited, one turn each way). Load inertias Table C-7 / C-10
# (0.089, 0.1 kg m^2) taken at the output.
B = _rotary_axis(
    "B",
    "tilting head (FHA-32C-50)",
    -math.radians(100.0),
    math.radians(100.0),
    MOTOR_FHA32,
    k_g=150e3,
    J_L=0.089,
    tau_out_max=281.0,
    i_noload=0.5,
    k_T_rms=1.11,
)
C = _rotary_axis(
    "C",
    "rotary head (FHA-40C-50)",
    -math.radians(360.0),
    math.radians(360.0),
    MOTOR_FHA40,
    k_g=300e3,
    J_L=0.1,
    tau_out_max=500.0,
    i_noload=0.72,
    k_T_rms=1.33,
)

GEISS_AXES: dict[str, Axis] = {a.name: a for a in (X, Y1, Y2, Z, B, C)}
"""Every axis of the GEISS machine by name: ``kind``, ``role``, ``x_min``/``x_max`` (SI)."""

GEISS_GANTRY = GantryParams(
    k_beam=100e6,  # N/m, chosen: stiff welded beam (first skew mode ~100 Hz)
    D_beam=0.05,  # chosen
)
GANTRY_AXES = ("Y1", "Y2")
"""Master and slave of the gantry; the master's scale closes both position loops."""


AXIS_CHOICES = ("X", "Y1", "Y2", "Y", "Z", "B", "C")
"""Axis names a scenario accepts; ``Y`` is the coupled gantry (Y1 master + Y2 slave)."""


def axes_for(axis: str) -> list[Axis]:
    """The presets behind an axis choice: ``Y`` gives ``[Y1, Y2]``, others one axis."""
    if axis == "Y":
        return [GEISS_AXES[g] for g in GANTRY_AXES]
    if axis not in GEISS_AXES:
        raise ValueError(f"unknown axis {axis!r}; axes are {', '.join(AXIS_CHOICES)}")
    return [GEISS_AXES[axis]]


def axis_table() -> list[dict[str, Any]]:
    """One row per axis for listings: name, kind, role, travel limits in SI and unit."""
    return [
        {
            "name": a.name,
            "kind": a.kind,
            "role": a.role,
            "x_min": a.x_min,
            "x_max": a.x_max,
            "unit": a.unit,
        }
        for a in GEISS_AXES.values()
    ]
