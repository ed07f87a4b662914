"""The CiA 402 drive state machine, both sides, without any CAN library.

``state_of(statusword)`` names the state a statusword reports; ``DriveControl`` is the
master's side (the bridge): from the wanted velocity and the last statusword it gives the
next controlword, one transition at a time (Shutdown, Switch on, Enable operation), a quick
stop on a zero velocity, nothing but "disable voltage" while the drive is in Fault (a fault is
reset only by ``fault_reset()``, never automatically). ``DriveStateMachine`` is the device's
side, for the simulated drive: controlword in, state and statusword out (CiA 402 figure
"state machine", quick stop option code 2: quick stop ramp, then Switch on disabled).
"""
from __future__ import annotations

from dataclasses import dataclass

NOT_READY = 'not_ready_to_switch_on'
SWITCH_ON_DISABLED = 'switch_on_disabled'
READY = 'ready_to_switch_on'
SWITCHED_ON = 'switched_on'
ENABLED = 'operation_enabled'
QUICK_STOP = 'quick_stop_active'
FAULT_REACTION = 'fault_reaction_active'
FAULT = 'fault'

# controlwords (bits 0 switch on, 1 enable voltage, 2 quick stop (active low), 3 enable
# operation, 7 fault reset)
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE = 0x000F
CW_FAULT_RESET = 0x0080

# statusword bits
SW_FAULT = 0x0008
SW_WARNING = 0x0080
SW_REMOTE = 0x0200

# (mask, value, state), checked in this order (CiA 402 table "statusword")
_STATES = [(0x004F, 0x0000, NOT_READY), (0x004F, 0x0040, SWITCH_ON_DISABLED),
           (0x006F, 0x0021, READY), (0x006F, 0x0023, SWITCHED_ON),
           (0x006F, 0x0027, ENABLED), (0x006F, 0x0007, QUICK_STOP),
           (0x004F, 0x000F, FAULT_REACTION), (0x004F, 0x0008, FAULT)]
_STATUSWORDS = {NOT_READY: 0x0000, SWITCH_ON_DISABLED: 0x0040, READY: 0x0021,
                SWITCHED_ON: 0x0023, ENABLED: 0x0027, QUICK_STOP: 0x0007,
                FAULT_REACTION: 0x000F, FAULT: 0x0008}


def state_of(statusword: int) -> str:
    """The CiA 402 state a statusword reports ('unknown' for a pattern of none)."""
    for mask, value, state in _STATES:
        if statusword & mask == value:
            return state
    return 'unknown'


def statusword_of(state: str, remote: bool = True) -> int:
    return _STATUSWORDS[state] | (SW_REMOTE if remote else 0)


@dataclass
class DriveControl:
    """The master's side of one drive: what to write into the controlword next."""

    statusword: int | None = None     # last one received
    wanted: float = 0.0               # rad/s, the last command
    reset_requested: bool = False
    transitions: int = 0

    @property
    def state(self) -> str:
        return 'unknown' if self.statusword is None else state_of(self.statusword)

    @property
    def faulted(self) -> bool:
        return self.state in (FAULT, FAULT_REACTION)

    def fault_reset(self) -> None:
        """Ask for one fault reset (a rising edge of bit 7, sent by the next ``controlword``)."""
        self.reset_requested = True

    def controlword(self) -> tuple[int, bool]:
        """(controlword, whether the velocity may be applied) for the current state and wish.

        Non-zero wish: one step along Switch on disabled -> Ready -> Switched on -> Operation
        enabled per statusword. Zero wish: quick stop (the drive ramps down and disables).
        Fault: disable voltage, or the fault-reset edge once when asked."""
        state = self.state
        if state in (FAULT, FAULT_REACTION):
            if self.reset_requested and state == FAULT:
                self.reset_requested = False
                return CW_FAULT_RESET, False
            return CW_DISABLE_VOLTAGE, False
        self.reset_requested = False
        if self.wanted == 0.0:
            if state in (ENABLED, QUICK_STOP):
                return CW_QUICK_STOP, False
            return CW_DISABLE_VOLTAGE, False
        if state == SWITCH_ON_DISABLED or state == QUICK_STOP:
            return CW_SHUTDOWN, False
        if state == READY:
            return CW_SWITCH_ON, False
        if state == SWITCHED_ON or state == ENABLED:
            return CW_ENABLE, state == ENABLED
        return CW_DISABLE_VOLTAGE, False          # not ready / unknown: wait


@dataclass
class DriveStateMachine:
    """The device's side (simulated drive): controlword in, state out."""

    state: str = SWITCH_ON_DISABLED
    last_controlword: int = 0
    error_code: int = 0

    @property
    def statusword(self) -> int:
        return statusword_of(self.state)

    @property
    def enabled(self) -> bool:
        return self.state == ENABLED

    def fault(self, error_code: int) -> None:
        self.state = FAULT
        self.error_code = error_code

    def command(self, cw: int) -> str:
        previous, self.last_controlword = self.last_controlword, cw
        s = self.state
        if s == FAULT:
            if cw & CW_FAULT_RESET and not previous & CW_FAULT_RESET:
                self.state = SWITCH_ON_DISABLED
                self.error_code = 0
            return self.state
        if not cw & 0x02:                                   # disable voltage
            self.state = SWITCH_ON_DISABLED
        elif not cw & 0x04:                                 # quick stop
            # transitions 7, 10, 11 + 12 (option code 2: ramp down, then Switch on disabled;
            # the simulated ramp is instantaneous)
            self.state = SWITCH_ON_DISABLED
        elif cw & 0x8F == CW_SHUTDOWN:
            if s in (SWITCH_ON_DISABLED, SWITCHED_ON, ENABLED):
                self.state = READY
        elif cw & 0x8F == CW_SWITCH_ON:
            if s == READY or s == ENABLED:
                self.state = SWITCHED_ON
        elif cw & 0x8F == CW_ENABLE:
            if s == SWITCHED_ON:
                self.state = ENABLED
            elif s == READY:
                self.state = SWITCHED_ON      # a drive takes one transition at a time
        return self.state
