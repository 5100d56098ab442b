"""The column names of a real mill's CSV export (four axes, eleven quantities each, the
program's columns), shared by the CSV reader's tests and ``benchmarks/csv_speed.py``."""

from __future__ import annotations

AXES = ("X1", "Y1", "Z1", "S1")
QUANTITIES = (
    "ActualPosition",
    "ActualVelocity",
    "ActualAcceleration",
    "CommandPosition",
    "CommandVelocity",
    "CommandAcceleration",
    "CurrentFeedback",
    "DCBusVoltage",
    "OutputCurrent",
    "OutputVoltage",
    "OutputPower",
)
MILL_COLUMNS = [f"{a}_{q}" for a in AXES for q in QUANTITIES] + [
    "M1_CURRENT_PROGRAM_NUMBER",
    "M1_sequence_number",
    "M1_CURRENT_FEEDRATE",
    "Machining_Process",
]
