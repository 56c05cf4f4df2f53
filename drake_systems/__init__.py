"""Drake systems of the WDPR harness: plant, drives, observer, controller, sources."""
