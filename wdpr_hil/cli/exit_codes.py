"""The exit codes of ``wdpr-hil``, one place for every command (README: Commands)."""

EXIT_HOST_NOT_HELD = 1     # check-host: the host does not hold the bus file's watchdogs
EXIT_BAD_INPUT = 2         # a bad file or argument (argparse's own code for a bad argument)
EXIT_BUS_OVERLOADED = 3    # a bus configuration above its load limit
EXIT_RIG_LINK = 4          # the rig link (CAN, or the rig itself) ended the run
EXIT_REPORT_FAILED = 5     # the report failed; summary.json and run.mcap are complete
EXIT_CHECK_FAILED = 6      # the pre-flight check failed (a HIL run refused)
EXIT_HOST_UNFIT = 7        # the host lacks what the run needs (room for a log's ring)
EXIT_INTERRUPTED = 130     # the shell's code for a process ended by SIGINT (campaigns)
