"""AxisWatch science core: drive models and acoustic-emission features.

Importable without the web stack (numpy, scipy, numba only).

Drive model symbols (SI inside; non-SI only at the edges, with the unit in the name):

=========  ==========================================  ==============
symbol     meaning                                     unit
=========  ==========================================  ==============
R_s        stator resistance per phase                 ohm
L_d, L_q   d/q inductances                             H
psi_f      magnet flux linkage (amplitude-invariant)   Wb
p          pole pairs                                  -
i_d, i_q   d/q currents (peak phase values)            A
u_d, u_q   d/q voltages                                V
u_dc       DC-link voltage                             V
theta_M    motor angle                                 rad
w_M        motor speed                                 rad/s
tau_M      motor torque                                N m
J_M, J_1   rotor / motor-side inertia                  kg m^2
r          load units per motor radian                 m/rad | rad/rad
x_L, v_L   load position, speed                        m, m/s | rad, rad/s
m_2        load mass / inertia                         kg | kg m^2
k, d       drive-train stiffness, damping              N/m, N s/m
lead       ballscrew lead h_S                          m
F_a        axial nut force                             N
F_f        load-side friction force                    N
kv         position-loop gain                          1/s
T_c        current-control period                      s
=========  ==========================================  ==============

Acoustic-emission symbols (:mod:`sim_core.ae`; EN 1330-9 hit terms):

=========  ==========================================  ==============
x, y       raw / band-passed AE record                 V
fs         sample rate                                 Hz
threshold  hit threshold (dB_AE = 20 log10(V / 1 uV))  V
hdt_s      hit-definition time                         s
hlt_s      hit-lockout time                            s
energy     integral of x^2 (Vallen eu = 1e-14 V^2 s)   V^2 s
=========  ==========================================  ==============

Health and life symbols (:mod:`sim_core.uncertainty`, ``.health``, ``.life``, ``.failure_modes``):

=========  ==========================================  ==============
u, u_rel   standard uncertainty, relative (GUM)        unit, 1
a          AE load factor RMS / baseline (Table 8-3)   1
f_w        life load factor (Table 8-3)                1
C_a        dynamic axial load rating (ISO 3408-5)      N
F_m        cubic-mean axial load                       N
n_m_rpm    time-mean nut speed (eq. 8-4)               rpm
a_1        reliability factor (eq. 8-1)                1
L, L_h     rating life (eq. 8-2, 8-3)                  rev, h
=========  ==========================================  ==============
"""

from . import ae, templates
from .ae import AEFeatures, compute_features
from .analytic import (
    kv_bound,
    position_loop_tf,
    two_mass_frequencies,
    velocity_loop_T_v,
)
from .calibration import MODEL_VERSION, CalibrationResult, calibrate
from .control import (
    AxisConfig,
    CurrentControlConfig,
    PositionControlConfig,
    SolverConfig,
    SpeedControlConfig,
    kv_from_siemens,
    kv_to_siemens,
)
from .failure_modes import FAILURE_MODES, DebounceConfig, FailureMode, debounce, likely_causes
from .health import (
    LoadFactorAssessment,
    assess_load_factor,
    classify,
    fit_feed_law,
    load_factor,
    load_factor_estimate,
)
from .identification import Identification, IdentificationError, identify
from .life import (
    BallscrewParams,
    Duty,
    DutyPhase,
    FAR_32x32,
    basic_life,
    duty_from_series,
    life_hours,
)
from .machines import GEISS_AXES, GEISS_GANTRY, Axis, AxisParams, GantryParams
from .parameters import model_parameters, parameter_names, with_overrides
from .profiles import (
    G01Moves,
    JerkLimited,
    LoadTable,
    Ramp,
    Sampled,
    Sine,
    Step,
    Trapezoid,
    Triangle,
)
from .reduced import ReducedParams, replay_reduced
from .residuals import Comparison, compare, move_metrics, replay, residual_metrics
from .results import SimulationError, SimulationResult
from .scenarios import run_scenario, warm_up
from .sensor_health import PLBCheck, SensorHealth, sensor_health
from .simulation import simulate
from .uncertainty import (
    Estimate,
    UncertaintyBudget,
    confident_exceedance,
    exceedance_probability,
)
from .wear_forecast import remaining_useful_life

__all__: list[str] = [
    # drive model (sim_core.simulation, .scenarios, .parameters, .machines, .profiles, ...)
    "GEISS_AXES",
    "GEISS_GANTRY",
    "MODEL_VERSION",
    "AEFeatures",  # acoustic emission: sim_core.ae (its full list is sim_core.ae.__all__)
    "Axis",
    "AxisConfig",
    "AxisParams",
    "CalibrationResult",
    "Comparison",
    "CurrentControlConfig",
    "G01Moves",
    "GantryParams",
    "Identification",
    "IdentificationError",
    "JerkLimited",
    "LoadTable",
    "PositionControlConfig",
    "Ramp",
    "ReducedParams",
    "Sampled",
    "SimulationError",
    "SimulationResult",
    "Sine",
    "SolverConfig",
    "SpeedControlConfig",
    "Step",
    "Trapezoid",
    "Triangle",
    "ae",
    "calibrate",
    "compare",
    "compute_features",
    "identify",
    "kv_bound",
    "kv_from_siemens",
    "kv_to_siemens",
    "model_parameters",
    "move_metrics",
    "parameter_names",
    "position_loop_tf",
    "replay",
    "replay_reduced",
    "residual_metrics",
    "run_scenario",
    "simulate",
    "templates",
    "two_mass_frequencies",
    "velocity_loop_T_v",
    "warm_up",
    "with_overrides",
]
__all__ += [
    # health decisions (sim_core.uncertainty, .health, .life, .failure_modes)
    "FAILURE_MODES",
    "BallscrewParams",
    "DebounceConfig",
    "Duty",
    "DutyPhase",
    "Estimate",
    "FAR_32x32",
    "FailureMode",
    "LoadFactorAssessment",
    "PLBCheck",
    "SensorHealth",
    "UncertaintyBudget",
    "assess_load_factor",
    "basic_life",
    "classify",
    "confident_exceedance",
    "debounce",
    "duty_from_series",
    "exceedance_probability",
    "fit_feed_law",
    "life_hours",
    "likely_causes",
    "load_factor",
    "load_factor_estimate",
    "remaining_useful_life",
    "sensor_health",
]
