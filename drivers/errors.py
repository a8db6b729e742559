"""The root of pantilt's exception tree, and the part of it the driver raises.

    PantiltError                      every error pantilt raises on purpose: exit code 1
     +-- UsageError                   bad input from a user: exit code 2
     |    +-- ConfigError             a configuration file (carries file:line)
     +-- MotionError                  the planner, the control loop or the driver refused to go on
     |    +-- LimitError              a commanded joint angle outside its limits (a bug: never clamped)
     +-- BusError                     anything on the wire: exit code 1
          +-- PortError               the port cannot be opened, is busy, or vanished
          +-- ServoError              one servo misbehaved (carries servo_id)
               +-- ServoTimeoutError  no reply in time
               +-- ServoCorruptError  reply failed its CRC or was malformed
               +-- ServoStatusError   the status packet carried an error number
               +-- ServoHardwareError the alert bit / Hardware Error Status (carries the bit names)
               +-- ServoWatchdogError its Bus Watchdog expired: it stopped and ignores goals
               +-- ModelMismatchError the servo is not the configured model
               +-- ServoMissingError  no servo answers at the configured ID

It lives here, at the bottom, so that the driver imports nothing above it. `pantilt.controller.errors`
re-exports every name and adds the user-level errors (sequences, targets, outputs, signals): one
tree, one exit-code table (the EXIT_* values below; an exit code is part of what an error is).
"""
from __future__ import annotations

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_SIGTERM = 143
EXIT_BROKEN_PIPE = 141   # stdout's reader went away (128 + SIGPIPE, as a shell reports it)


class PantiltError(Exception):
    """Root of every error pantilt raises on purpose."""

    exit_code = EXIT_FAILURE


class UsageError(PantiltError):
    """The user gave something pantilt cannot accept; nothing has moved."""

    exit_code = EXIT_USAGE


class ConfigError(UsageError):
    """A configuration problem, located as ``file:line`` when the file is known."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        self.path, self.line, self.reason = path, line, message
        where = path if line is None else f"{path}:{line}"
        super().__init__(f"{where}: {message}" if path else message)


class MotionError(PantiltError):
    """The planner or the control loop refused to continue."""


class LimitError(MotionError):
    """A joint angle outside its limits reached the point of being commanded. Always a bug."""


class BusError(PantiltError):
    """Anything that went wrong on the wire."""


class PortError(BusError):
    """The serial port cannot be opened, is in use by another controller, or vanished."""


class ServoError(BusError):
    """One servo misbehaved; ``servo_id`` says which."""

    def __init__(self, message: str, servo_id: int | None = None):
        self.servo_id = servo_id
        super().__init__(message)


class ServoTimeoutError(ServoError):
    """No status packet arrived within the packet timeout."""


class ServoCorruptError(ServoError):
    """A status packet failed its CRC check or was malformed."""


class ServoStatusError(ServoError):
    """The status packet carried a non-zero error number (Result Fail, Access Error, ...)."""

    def __init__(self, message: str, servo_id: int | None = None, error_number: int = 0):
        self.error_number = error_number
        super().__init__(message, servo_id)


class ServoHardwareError(ServoError):
    """The servo latched a hardware error; only a REBOOT clears it."""

    def __init__(self, message: str, servo_id: int | None = None, status_bits: int = 0,
                 bit_names: tuple[str, ...] = ()):
        self.status_bits, self.bit_names = status_bits, bit_names
        super().__init__(message, servo_id)


class ServoWatchdogError(ServoError):
    """The servo's Bus Watchdog expired (it heard nothing for its watchdog time): it stopped, and
    refuses goals until the watchdog is cleared."""


class ModelMismatchError(ServoError):
    """The servo at the configured ID reports another model number."""


class ServoMissingError(ServoError):
    """No servo answers at a configured ID."""
