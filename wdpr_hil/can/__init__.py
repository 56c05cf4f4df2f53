"""The CAN side of the harness: the IMAC-style protocol (from its DBC), bus load, and
the host link with its fault injection.  No Drake here."""
