# The IMAC-style motion controller's own torque-mode protocol in classic CAN frames (at most
# 8 bytes each, no data phase) on one channel: for a controller without CAN FD. Its frames
# need about 223 % of a 1 Mbit/s bus at a 1-ms period (`wdpr-hil bus-load --bus imac_classic`
# exits 3); it fits from a 3-ms control period on (about 75 %; --period 0.003).
name: imac_classic
# Protocol profile: the IMAC-style controller's DBC (rigs/can/imac_torque_mode.dbc).
profile: imac
# Protocol variant: classic (classic CAN frames of the same DBC, several a period each way).
variant: classic
channels:
  # One channel to the controller; node ids are the axes 1..8 its frames address.
  - name: can0
    node_ids: [1, 2, 3, 4, 5, 6, 7, 8]
# Nominal (arbitration) bit rate, bit/s (estimate: the usual 1 Mbit/s of a drive bus).
bitrate: 1000000
# CAN FD data-phase bit rate, bit/s (0: classic CAN has no data phase).
data_bitrate: 0
# Highest bus load the harness accepts, fraction (the usual 80 % design ceiling).
max_bus_load: 0.8
# Heartbeat period each way, s (estimate: 20 Hz, as CANopen heartbeats are usually set).
heartbeat_period_s: 0.05
# Wall time without a valid command before the rig turns torque off in a paced
# run, s (issue 3's 3 periods at the rig's 1-ms period; `wdpr-hil check-host`
# says what this host needs).
command_timeout_s: 0.003
# Wall time without fresh feedback before the harness stops a paced run, s (issue 3's
# 3 periods at the rig's 1-ms period; lock-step: that many periods, rounded up).
feedback_timeout_s: 0.003
# Consecutive checksum or counter errors before the rig turns torque off (estimate: 3, as the
# command and feedback timeouts of issue 3).
max_consecutive_frame_errors: 3
# Lock-step only: wall time to wait for the peer's frame before counting it lost, s
# (estimate: 200 periods at 1 ms, far above a healthy round trip of about 0.6 ms).
lockstep_timeout_s: 0.2
# Lock-step only: wall time without a valid command before the rig turns torque off, s
# (the mechanism waits for commands in lock-step, so this only catches a host that is gone;
# long enough for a slow guest such as user-mode-linux).
lockstep_command_timeout_s: 3.0
# CAN database of the protocol, relative to this file.
dbc: imac_torque_mode.dbc
