"""The allowed values of every choice option: ``--help`` lists them, and a wrong value is a
one-line error (exit 2) naming the option.

Each tuple is a copy of the registry that defines the values (named beside it), because
importing those registries here would load the planners, the simulator and matplotlib
on every start of the command line: ``uavmission --help`` and each shell-completion
request took ten times longer that way.  ``tests/cli/test_choices.py`` fails when a copy
differs from its registry, so they cannot drift apart unnoticed.
"""

from __future__ import annotations

from uavmission.cli._common import choice

# uavmission.api.plan.MODES
MODES = ("receding", "offline")
# uavmission.planners.PLANNER_KINDS
PLANNER_KINDS = ("mpc", "mpc-local", "lawnmower", "greedy")
# uavmission.api.simulate.PLANTS, COMMANDS, GPS, TURBULENCE
PLANTS = ("double-integrator", "quadrotor")
COMMANDS = ("setpoint", "waypoint-slice", "trajectory")
GPS = ("none", "gps", "rtk")
HEIGHT = ("baro", "gps")
TURBULENCE = ("none", "light", "moderate", "severe")
# uavmission.exporters.EXPORTERS (its keys), EndAction and Firmware
EXPORT_FORMATS = ("csv", "qgc-plan", "qgc-wpl", "geojson")
END_ACTIONS = ("rtl", "land", "hold")
FIRMWARES = ("px4", "ardupilot")
# uavmission.api.report.FORMATS
REPORT_FORMATS = ("png", "svg", "pdf")

Mode = choice("Mode", MODES)
Planner = choice("Planner", PLANNER_KINDS)
Plant = choice("Plant", PLANTS)
Command = choice("Command", COMMANDS)
Gps = choice("Gps", GPS)
Height = choice("Height", HEIGHT)
Turbulence = choice("Turbulence", TURBULENCE)
ExportFormat = choice("ExportFormat", EXPORT_FORMATS)
End = choice("End", END_ACTIONS)
FirmwareChoice = choice("FirmwareChoice", FIRMWARES)
ReportFormat = choice("ReportFormat", REPORT_FORMATS)

__all__ = [
    "Command",
    "End",
    "ExportFormat",
    "FirmwareChoice",
    "Gps",
    "Height",
    "Mode",
    "Planner",
    "Plant",
    "ReportFormat",
    "Turbulence",
]
