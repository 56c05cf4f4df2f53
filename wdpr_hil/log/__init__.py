"""MCAP run logs: written while a run goes, read back for reports."""
