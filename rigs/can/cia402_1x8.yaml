# Eight standard CiA 402 servo drives on ONE classic CAN channel: SYNC (0x080) and per drive
# one RPDO (4 bytes) and one TPDO (8 bytes) each period need 55 + 8 x (95 + 135) = 1895 bits
# with worst-case stuffing, about 190 % of 1 Mbit/s at a 1-ms period: `wdpr-hil bus-load --bus
# cia402_1x8` refuses it (exit 3); it fits from a 2.5-ms period on (about 77 %).
name: cia402_1x8
# Protocol profile: CANopen (CiA 301) drives with the CiA 402 drive profile.
profile: cia402
# Variant: cst, cyclic synchronous torque (mode of operation 0x6060 = 10), the paper's
# "servo driver set to the torque mode".
variant: cst
# Channels in drive order: drive i (motor i + 1 of the rig) is the i-th node id over all
# channels; node ids 1..8 (CiA 301 allows 1..127).
channels:
  - name: can0
    node_ids: [1, 2, 3, 4, 5, 6, 7, 8]
# Bit rate of every channel, bit/s (classic CAN's highest, 1 Mbit/s, as the issue assumes;
# CANopen has no CAN FD).
bitrate: 1000000
# CAN FD data-phase bit rate, bit/s (0: classic CAN has no data phase).
data_bitrate: 0
# Highest load the harness accepts on any channel, fraction (the usual 80 % design ceiling,
# as for the imac buses).
max_bus_load: 0.8
# Heartbeat period of the drives (0x1017) and of the host, s (estimate: 20 Hz, as CANopen
# heartbeats are usually set; as for the imac buses).
heartbeat_period_s: 0.05
# Wall time without a valid RPDO (and SYNC) before a drive turns torque off in a paced
# run, s (issue 3's 3 periods at the rig's 1-ms period, as imac; `wdpr-hil check-host`
# says what this host needs).
command_timeout_s: 0.003
# Wall time without a fresh TPDO before the harness stops a paced run, s (issue 3's
# 3 periods at the rig's 1-ms period, as imac; lock-step: that many periods, rounded up).
feedback_timeout_s: 0.003
# Consecutive bad frames before a drive turns torque off (estimate: 3, as imac).
max_consecutive_frame_errors: 3
# Lock-step only: wall time to wait for the peer's frames before counting them lost, s
# (as imac: 200 periods at 1 ms, far above a healthy round trip).
lockstep_timeout_s: 0.2
# Lock-step only: wall time without SYNC and RPDOs before the drives turn torque off, s
# (as imac: only catches a host that is gone; long enough for user-mode-linux).
lockstep_command_timeout_s: 3.0
# The drive's electronic data sheet (CiA 306 EDS: object dictionary, PDO mapping), relative
# to this file.
eds: cia402_servo.eds
