"""Object-dictionary indices, NMT states, COB-ID bases and EMCY codes of the CiA 402
profile as the harness uses them (CiA 301, CiA 402; rigs/can/cia402_servo.eds)."""

import canopen.emcy

# ---- object dictionary (index; sub-index 0 unless said) ------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
CYCLE_PERIOD = 0x1006            # UINT32, us
CONSUMER_HEARTBEAT = 0x1016      # ARRAY of UINT32: producer node id << 16 | time in ms
PRODUCER_HEARTBEAT = 0x1017      # UINT16, ms
RPDO1_COMMUNICATION = 0x1400
RPDO1_MAPPING = 0x1600
TPDO1_COMMUNICATION = 0x1800
TPDO1_MAPPING = 0x1A00
ERROR_CODE = 0x603F              # UINT16, the last EMCY's code
ABORT_CONNECTION_OPTION = 0x6007  # INT16
CONTROLWORD = 0x6040             # UINT16
STATUSWORD = 0x6041              # UINT16
QUICK_STOP_OPTION = 0x605A       # INT16
MODES_OF_OPERATION = 0x6060      # INT8
MODES_OF_OPERATION_DISPLAY = 0x6061  # INT8
POSITION_ACTUAL = 0x6064         # INT32, encoder counts
VELOCITY_ACTUAL = 0x606C         # INT32, encoder counts per second
TARGET_TORQUE = 0x6071           # INT16, per mille of MOTOR_RATED_TORQUE
MAX_TORQUE = 0x6072              # UINT16, per mille of MOTOR_RATED_TORQUE
MOTOR_RATED_TORQUE = 0x6076      # UINT32, mN m
TORQUE_ACTUAL = 0x6077           # INT16, per mille of MOTOR_RATED_TORQUE
ENCODER_RESOLUTION = 0x608F      # sub 1 increments, sub 2 motor revolutions
INTERPOLATION_PERIOD = 0x60C2    # sub 1 value (UINT8), sub 2 index (INT8): value * 10^index s

DEVICE_PROFILE_402 = 0x0192      # low 16 bits of DEVICE_TYPE for a CiA 402 device
MODE_CST = 10                    # cyclic synchronous torque

# What the harness maps, in this order (index, sub-index, bits).
RPDO1_OBJECTS = ((CONTROLWORD, 0, 16), (TARGET_TORQUE, 0, 16))
TPDO1_OBJECTS = ((POSITION_ACTUAL, 0, 32), (VELOCITY_ACTUAL, 0, 32))
SYNCHRONOUS = 1                  # PDO transmission type: every SYNC

# ---- COB-IDs (CiA 301 predefined connection set) -------------------------------------
NMT_COB_ID = 0x000
SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
RPDO1_BASE = 0x200
HEARTBEAT_BASE = 0x700

# ---- NMT ---------------------------------------------------------------------------
NMT_OPERATIONAL = 5               # heartbeat state byte
NMT_STATE_NAMES = {0: "BOOT-UP", 4: "STOPPED", 5: "OPERATIONAL", 127: "PRE-OPERATIONAL"}

# ---- error register bits (0x1001) ---------------------------------------------------
ERROR_GENERIC = 0x01
ERROR_COMMUNICATION = 0x10
ERROR_PROFILE = 0x20

# ---- EMCY codes the emulated drives send (CiA 301 / CiA 402 tables) -----------------
EMCY_HEARTBEAT = 0x8130          # life guard or heartbeat error (CiA 301)
EMCY_VELOCITY = 0x8400           # velocity speed controller: over-speed (CiA 402)
EMCY_SYNC = 0x8700               # sync controller: SYNC lost (CiA 402)
EMCY_DESCRIPTIONS = {
    EMCY_HEARTBEAT: "heartbeat error (the host's heartbeat lost)",
    EMCY_VELOCITY: "velocity speed controller (over-speed)",
    EMCY_SYNC: "sync controller (SYNC lost)",
}

# ---- abort connection option (0x6007): what a drive in Operation enabled does on NMT
# leaving Operational or on a heartbeat lost
ABORT_NO_ACTION = 0
ABORT_FAULT = 1
ABORT_DISABLE_VOLTAGE = 2
ABORT_QUICK_STOP = 3


def nmt_state_name(code):
    """Name of an NMT state byte of a heartbeat (toggle bit masked)."""
    return NMT_STATE_NAMES.get(code & 0x7F, f"state {code & 0x7F}")


def emcy_description(code):
    """What an EMCY code says: the known ones by name, else CiA 301's class."""
    if code in EMCY_DESCRIPTIONS:
        return EMCY_DESCRIPTIONS[code]
    return canopen.emcy.EmcyError(code, 0, b"", 0.0).get_desc() or "unknown"
