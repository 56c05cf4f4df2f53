"""Offline design and checks: the observer LMI of eq. (38) with its sampling
constraint, the pre-flight trajectory check (wrench feasibility, drive limits,
clearances)."""
