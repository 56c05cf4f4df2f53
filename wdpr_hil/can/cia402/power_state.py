"""The CiA 402 power state machine, pure: states, statusword, controlword commands and
transitions (CiA 402-2 section "Device control"; the patterns of ../shared/DESIGN.md).

The drive side (:mod:`emulated_drives`) steps :func:`next_state` on each controlword and
calls :func:`fault`, :func:`fault_reaction_done` and :func:`quick_stop_done` for what
happens by itself; the harness side (:mod:`drive_link`) reads a statusword with
:func:`state_of_statusword` and sends :func:`controlword_toward_enabled`.
"""

import enum


class PowerState(enum.IntEnum):
    """The eight states of the CiA 402 power state machine."""

    NOT_READY_TO_SWITCH_ON = 0
    SWITCH_ON_DISABLED = 1
    READY_TO_SWITCH_ON = 2
    SWITCHED_ON = 3
    OPERATION_ENABLED = 4
    QUICK_STOP_ACTIVE = 5
    FAULT_REACTION_ACTIVE = 6
    FAULT = 7


S = PowerState

# statusword (mask, value) of each state: bits 0 ready to switch on, 1 switched on,
# 2 operation enabled, 3 fault, 5 quick stop (0: active), 6 switch on disabled
STATUSWORD_PATTERNS = {
    S.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    S.SWITCH_ON_DISABLED: (0x4F, 0x40),
    S.READY_TO_SWITCH_ON: (0x6F, 0x21),
    S.SWITCHED_ON: (0x6F, 0x23),
    S.OPERATION_ENABLED: (0x6F, 0x27),
    S.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    S.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    S.FAULT: (0x4F, 0x08),
}
STATUS_VOLTAGE_ENABLED = 0x0010   # bit 4: power applied to the motor stage
STATUS_REMOTE = 0x0200            # bit 9: the controlword is obeyed
_VOLTAGE_ON = (S.READY_TO_SWITCH_ON, S.SWITCHED_ON, S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE,
               S.FAULT_REACTION_ACTIVE)


class Command(enum.Enum):
    """What a controlword asks (CiA 402's device control commands)."""

    SHUTDOWN = "shutdown"                  # 0xxx x110
    SWITCH_ON = "switch on"                # 0xxx 0111 (from Operation enabled: disable operation)
    ENABLE_OPERATION = "enable operation"  # 0xxx 1111
    DISABLE_VOLTAGE = "disable voltage"    # 0xxx xx0x
    QUICK_STOP = "quick stop"              # 0xxx x01x
    FAULT_RESET = "fault reset"            # rising edge of bit 7
    NONE = "none"                          # bit 7 held high: no command


# The controlwords the harness sends for each command.
CONTROLWORD = {
    Command.SHUTDOWN: 0x06, Command.SWITCH_ON: 0x07, Command.ENABLE_OPERATION: 0x0F,
    Command.DISABLE_VOLTAGE: 0x00, Command.QUICK_STOP: 0x02, Command.FAULT_RESET: 0x80,
}
FAULT_RESET_BIT = 0x80


def statusword(state):
    """The statusword of ``state``: its pattern, voltage-enabled and remote bits."""
    _, value = STATUSWORD_PATTERNS[PowerState(state)]
    return value | STATUS_REMOTE | (STATUS_VOLTAGE_ENABLED if state in _VOLTAGE_ON else 0)


def state_of_statusword(word):
    """The state a statusword shows; ValueError for a word that matches none."""
    for state, (mask, value) in STATUSWORD_PATTERNS.items():
        if word & mask == value:
            return state
    raise ValueError(f"statusword 0x{word:04X} matches no CiA 402 state")


def command_of(controlword, previous_controlword):
    """The command of ``controlword`` given the one before (fault reset is an edge)."""
    if controlword & FAULT_RESET_BIT:
        return Command.FAULT_RESET if not previous_controlword & FAULT_RESET_BIT \
            else Command.NONE
    if not controlword & 0x02:
        return Command.DISABLE_VOLTAGE
    if not controlword & 0x04:
        return Command.QUICK_STOP
    if not controlword & 0x01:
        return Command.SHUTDOWN
    return Command.ENABLE_OPERATION if controlword & 0x08 else Command.SWITCH_ON


def quick_stop_stays(option):
    """Whether a quick stop with option code ``option`` (0x605A) stays in Quick stop
    active (5-8) rather than going on to Switch on disabled (0-4)."""
    return 5 <= option <= 8


# transitions on a command: state -> {command: next state}; a command a state does not
# list leaves it where it is
_ON_COMMAND = {
    S.SWITCH_ON_DISABLED: {Command.SHUTDOWN: S.READY_TO_SWITCH_ON},            # 2
    S.READY_TO_SWITCH_ON: {Command.SWITCH_ON: S.SWITCHED_ON,                   # 3
                           Command.ENABLE_OPERATION: S.OPERATION_ENABLED,      # 3 + 4
                           Command.DISABLE_VOLTAGE: S.SWITCH_ON_DISABLED,      # 7
                           Command.QUICK_STOP: S.SWITCH_ON_DISABLED},          # 7
    S.SWITCHED_ON: {Command.ENABLE_OPERATION: S.OPERATION_ENABLED,             # 4
                    Command.SHUTDOWN: S.READY_TO_SWITCH_ON,                    # 6
                    Command.DISABLE_VOLTAGE: S.SWITCH_ON_DISABLED,             # 10
                    Command.QUICK_STOP: S.SWITCH_ON_DISABLED},                 # 10
    S.OPERATION_ENABLED: {Command.SWITCH_ON: S.SWITCHED_ON,                    # 5
                          Command.SHUTDOWN: S.READY_TO_SWITCH_ON,              # 8
                          Command.DISABLE_VOLTAGE: S.SWITCH_ON_DISABLED,       # 9
                          Command.QUICK_STOP: S.QUICK_STOP_ACTIVE},            # 11
    S.QUICK_STOP_ACTIVE: {Command.DISABLE_VOLTAGE: S.SWITCH_ON_DISABLED},      # 12
    S.FAULT: {Command.FAULT_RESET: S.SWITCH_ON_DISABLED},                      # 15
}


def next_state(state, command, quick_stop_option=2):
    """The state after ``command`` in ``state`` (transitions 2-12, 15, 16).

    Enable operation in Quick stop active returns to Operation enabled only with a
    quick-stop option of 5-8 (transition 16).  Not ready to switch on and Fault reaction
    active obey no command; Fault only a fault reset.
    """
    state = PowerState(state)
    if (state == S.QUICK_STOP_ACTIVE and command == Command.ENABLE_OPERATION
            and quick_stop_stays(quick_stop_option)):
        return S.OPERATION_ENABLED
    return _ON_COMMAND.get(state, {}).get(command, state)


def fault(state):
    """A fault occurs (transition 13): Fault reaction active, unless already faulted."""
    state = PowerState(state)
    return state if state in (S.FAULT_REACTION_ACTIVE, S.FAULT) else S.FAULT_REACTION_ACTIVE


def fault_reaction_done(state):
    """The fault reaction ended (transition 14): Fault reaction active -> Fault."""
    return S.FAULT if state == S.FAULT_REACTION_ACTIVE else PowerState(state)


def quick_stop_done(state, quick_stop_option):
    """The quick stop ended (transition 12 by itself for options 0-4)."""
    if state == S.QUICK_STOP_ACTIVE and not quick_stop_stays(quick_stop_option):
        return S.SWITCH_ON_DISABLED
    return PowerState(state)


def applies_torque(state):
    """Whether a drive in ``state`` applies the target torque (Operation enabled only)."""
    return state == S.OPERATION_ENABLED


def controlword_toward_enabled(state):
    """The controlword that takes a drive in ``state`` one step toward Operation enabled,
    or None where the drive must be waited for (Not ready to switch on, Fault reaction
    active) or is there already.  For Fault it is the fault reset (bit 7), which acts
    on a rising edge: the caller sends a word without bit 7 first."""
    step = {S.SWITCH_ON_DISABLED: Command.SHUTDOWN,
            S.READY_TO_SWITCH_ON: Command.SWITCH_ON,
            S.SWITCHED_ON: Command.ENABLE_OPERATION,
            S.QUICK_STOP_ACTIVE: Command.DISABLE_VOLTAGE,
            S.FAULT: Command.FAULT_RESET}.get(PowerState(state))
    return None if step is None else CONTROLWORD[step]
