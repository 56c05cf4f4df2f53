"""The CiA 402 drive profile (CANopen, cyclic synchronous torque mode) over python-can.

Modules, one job each:

- :mod:`objects`: the object-dictionary indices, NMT states and EMCY codes used here;
- :mod:`scaling`: N m, rad and rad/s to and from the drive's units (from the rig file);
- :mod:`power_state`: the CiA 402 power state machine, pure;
- :mod:`pdo_layout`: the cyclic frames' byte layout from a PDO mapping (``struct``);
- :mod:`drive_link`: the harness's end (``canopen`` for NMT, SDO, heartbeat and EMCY;
  its own cyclic path);
- :mod:`emulated_drives`: CiA 402 drives on ``canopen.LocalNode`` around one mechanism;
- :mod:`buses`: one python-can bus per channel of the bus file.
"""
