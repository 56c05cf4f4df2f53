"""The harness's exceptions, one place for all layers.

The command line maps them to its exit codes (:mod:`wdpr_hil.cli.app`): 2 for a bad
file or argument (:class:`ConfigError`, :class:`JacobianTableError`,
:class:`RunRecordError`, :class:`CampaignError`), 3 for :class:`BusOverloadError`,
4 for :class:`RigLinkError`, 6 for :class:`PreflightRefused`, 7 for
:class:`HostResourceError`.
"""


class ConfigError(ValueError):
    """A configuration file is malformed; the message names file and field."""

    def __init__(self, path, field, problem):
        self.path = str(path)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.path}: field '{field}': {problem}")


class JacobianTableError(ValueError):
    """A Jacobian table cannot be built, loaded, or used at a pose."""


class RunRecordError(ValueError):
    """The file is not a run log of this harness (or misses what a report needs)."""


class CampaignError(ValueError):
    """A campaign cannot start or continue (the message says why and what to do)."""


class RunStopped(RuntimeError):
    """Raised inside a run (e.g. by the CAN link) to end it cleanly: not a divergence,
    not a crash; the message becomes the stop reason."""


class RigLinkError(RunStopped):
    """The run must stop because of the link or the rig (drives already disabled)."""


class PreflightRefused(RuntimeError):
    """A HIL run refused because its trajectory failed the pre-flight check."""


class HostResourceError(RuntimeError):
    """The host lacks what a run needs (e.g. room in /dev/shm or the temp folder for a
    log's shared ring); raised before the run starts, the message names what is missing,
    how much there is and what to do."""


class BusOverloadError(Exception):
    """The configured protocol variant and period overload the CAN bus.

    Parameters
    ----------
    report : wdpr_hil.can.bus_load.BusLoadReport
        The load that was refused.
    """

    def __init__(self, report):
        self.report = report
        profile = getattr(report, "profile", "imac")
        channel = getattr(report, "channel", "")
        if profile == "cia402":
            what = (f"channel {channel} of the CiA 402 bus" if channel else "the CiA 402 bus")
            advice = ("spread the drives over more channels (a bus file with more channels, "
                      "e.g. --bus cia402_4x2) or use a longer control period "
                      "(control.period_s, --period)")
        else:
            what = f"the {report.variant} variant"
            if report.variant == "fd":
                advice = ("use a longer control period (control.period_s) or a higher CAN FD "
                          "data bit rate (data_bitrate of the bus file)")
            else:
                advice = ("use the CAN FD variant (variant: fd in the bus file, e.g. --bus "
                          "imac_fd; can.variant: fd in a rig file's can section) or a longer "
                          "control period (control.period_s)")
        super().__init__(
            f"CAN bus overloaded: {what} at a {report.period_s * 1e3:g} ms control period "
            f"needs {100 * report.load:.1f} % of the bus, above the limit of "
            f"{100 * report.max_load:.0f} % (max_bus_load of the bus file); {advice}")
