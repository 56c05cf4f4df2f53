"""Reports: HTML pages and figures of runs, comparisons and campaigns, made from logs
and records alone (no Drake system is imported here)."""
