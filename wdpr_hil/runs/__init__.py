"""Runs: simulation and HIL runs of the Drake Diagram, the rig emulator, run summaries
and records, robustness campaigns."""
