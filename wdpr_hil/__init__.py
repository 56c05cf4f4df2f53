"""wdpr-hil: hardware-in-the-loop harness for the 8-wire parallel robot of the wind tunnel."""

__version__ = "0.1.0"
