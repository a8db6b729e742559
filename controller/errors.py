"""The one exception tree of pantilt.

    PantiltError                      every error pantilt raises on purpose
     +-- UsageError                   bad input from a user: exit code 2
     |    +-- ConfigError             a configuration file (carries file:line)
     |    +-- SequenceError           a sequence file (carries file:line:column)
     |    +-- TargetError             a target no joint configuration can reach
     |    +-- InputValueError         a bad number (NaN, zero quaternion, negative speed)
     +-- MotionError                  the planner or the control loop refused to go on
     |    +-- LimitError              a commanded joint angle outside its limits (a bug: never clamped)
     |    +-- MotionInterrupted       a stop signal stopped a move: exit 128 + its number
     |    +-- FollowingError          a joint's read-back stopped following its command (carries servo_id)
     +-- OutputError                  a trace or plot could not be written: exit code 1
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

Foreign exceptions are re-raised as one of these `from` the original, so the CLI can print one line
and choose the exit code without catching anything else.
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


class SequenceError(UsageError):
    """A sequence-file problem, located as ``file:line:column``."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None,
                 column: int | None = None):
        self.path, self.line, self.column, self.reason = path, line, column, message
        where = path or "<sequence>"
        if line is not None:
            where += f":{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {message}")


class TargetError(UsageError):
    """A target outside what the head can reach within its configured limits."""


class InputValueError(UsageError):
    """A value that is not a usable number: NaN, infinite, zero-length, negative where it cannot be."""


class MotionError(PantiltError):
    """The planner or the control loop refused to continue."""


class LimitError(MotionError):
    """A joint angle outside its limits reached the point of being commanded. Always a bug."""


class OutputError(PantiltError):
    """A file the user asked for (a trace, a plot) could not be written; says which and why."""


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


class FollowingError(MotionError):
    """A joint's read-back stayed beyond the following tolerance of its command for the following
    timeout; the message names the joint, its servo and the likely cause."""

    def __init__(self, message: str, servo_id: int | None = None):
        self.servo_id = servo_id
        super().__init__(message)


class MotionInterrupted(MotionError):
    """A stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) arrived during a bus session; a moving
    head was decelerated to a stop first. Exit code 128 + the signal number."""

    def __init__(self, message: str, signal_number: int):
        self.signal_number = signal_number
        self.exit_code = 128 + int(signal_number)
        super().__init__(message)
