"""uavmission: plan, simulate and export UAV surveillance missions with MPC."""

__version__ = "0.1.0"
