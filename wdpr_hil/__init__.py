"""wdpr-hil: hardware-in-the-loop harness for the 8-wire parallel robot of the wind tunnel.

The subpackages are the layers of the harness, each importing only the layers below
it (``tests/test_import_layers.py`` checks it on every import, function-level ones
included)::

    cli         one module per command; all argparse code
    report      HTML reports and figures, from a run's MCAP log alone
    runs        simulation and HIL runs, the rig emulator, summaries, records, campaigns
    drake_systems   (its own top-level package) the Drake LeafSystems and Diagrams
    design | can | log | testing
                observer LMI and pre-flight checks | CAN protocol, bus load, host link |
                MCAP logs | user-mode-linux runner, headless browser (test helpers)
    config      rig, gain, trajectory, acceptance and campaign files
    model       numerics: kinematics, nominal model, plant and control kernels (numba),
                tension distribution, Jacobian tables, pose estimation

plus the base modules every layer may use: :mod:`wdpr_hil.errors`,
:mod:`wdpr_hil.defaults` (the bundled files), :mod:`wdpr_hil.files` (atomic writes)
and :mod:`wdpr_hil.json_values`.  ``config`` sits above ``model`` because a rig file
is checked with the model's kinematics (zero-length wires, a singular J at home).
"""

__version__ = "0.1.0"
