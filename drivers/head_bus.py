"""`HeadBus`: the pan-tilt head on a Dynamixel bus, in degrees.

Lifecycle (a context manager: `with HeadBus(head) as bus:` opens, and closes on the way out):

    open()    open the device exclusively (PortError "port busy" when another controller holds it):
              the configured port, or the pty of an `embedded` emulator handed over by the
              controller for port `sim` (`pantilt.controller.runtime.sim_factory`), closed with it
    survey()  reads only: ping each joint's servo and check its model, read its settings, torque and
              present position, refuse a joint outside its configured limits (ConfigError naming
              the limit's file:line). Every check that can refuse is here, so a refusal changes
              nothing on the head; start() runs it first.
    start()   survey(), then configure each servo: EEPROM settings (Return
              Delay 0, position mode, Drive Mode 0, position limits = the configured angle limits)
              are read, and only when one differs is torque switched off to write them (logged,
              naming the servo and the change); RAM settings (Bus Watchdog 0, Profile
              Acceleration 0 so each streamed goal is followed directly, Profile Velocity
              1.25 x max_velocity_dps: the servo's own speed cap) are written with torque as it
              is; a servo already holding keeps its goal and torque untouched, any other gets
              goal = present position, then torque on; first reading
    per tick  write_goal_deg(pan, tilt)   one SYNC_WRITE of both Goal Positions (LimitError outside
                                          the limits: never clamped); arms the Bus Watchdog; the
                                          tick's SYNC_READ request goes out in the same write
              read_present()              collects that SYNC_READ of Present Velocity..Present
                                          Position (a fresh one if called later than 2 ms after)
              prepare_goal_deg(pan, tilt) optional: builds the next tick's packet ahead, while this
                                          tick's replies are on the wire
    end       apply_exit_policy()         per joint: hold (torque stays on) or torque_off; watchdog off
              close()

Faults while streaming: a timed-out or corrupt read is re-sent while the tick's budget lasts; a
tick that still failed returns the last good values marked `stale`; `max_consecutive_failures`
failed ticks in a row (and SILENCE_MIN_S without a reply; BUS_SILENCE_MIN_S when no servo answers)
raise the servo's ServoTimeoutError / ServoCorruptError, naming it and what was last heard from it.
A status packet's alert bit raises ServoHardwareError with the Hardware Error Status bits by name.
A servo heard again after a silence of at least half its Bus Watchdog time (a stalled bus) has its
watchdog read: an expired one (it stopped, and refuses goals) is re-armed when the servo stood at
its last goal (nothing jumps), else ServoWatchdogError: the plan moved on meanwhile and the servo
would jump to catch up. `lag_cause(id)` says why a servo does not follow.
The SDK's sync read keeps no error byte; this driver decodes clean
replies itself and hands anything unusual to the SDK's readRx, so the alert bit costs nothing extra
(`ServoBus.sync_write_then_read`, `ServoBus.sync_read`).

Directions and zero offsets are applied by `units.JointUnits`; the servos' own Drive Mode reverse
bit and Homing Offset are left at 0. The head's settings are anything shaped like
`head_settings.HeadSettings` (the controller's HeadConfig).
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol

from .control_table import model_name_of_number, model_number_of, protocol_of
from .errors import (
    ConfigError,
    LimitError,
    ModelMismatchError,
    MotionError,
    PortError,
    ServoCorruptError,
    ServoError,
    ServoMissingError,
    ServoTimeoutError,
    ServoWatchdogError,
)
from .head_settings import HeadSettings, JointSettings
from .readings import Reading, ServoStatus
from .registers import registers_for
from .servo_bus import FaultCounters, ServoBus, WriteThenRead, hardware_error_names
from .silence import BUS_SILENCE_MIN_S, SILENCE_MIN_S
from .transport import Transport, open_link, open_port
from .units import JointUnits, temperature_degc, voltage_v
from .x_series import WATCHDOG_MAX_UNITS, WATCHDOG_UNIT_MS

log = logging.getLogger("pantilt")

OPERATING_MODE_POSITION = 3        # e-Manual: Operating Mode (11)
# Profile Velocity = this x max_velocity_dps: the margin Protocol 1.0's Moving Speed has (head_bus1.SPEED_MARGIN)
PROFILE_VELOCITY_MARGIN = 1.25
PROFILE_VELOCITY_MAX = 32767      # the register's range (the servo also caps it at its Velocity Limit)
DRIVE_MODE_STREAMING = 0           # velocity-based profile, normal direction, no torque-on-by-goal
WATCHDOG_TICKS = 3                 # ticks a watchdog lasts at least: one late tick must not trip it
SETUP_RETRIES = 5                  # re-sends of a start-up / status transaction (idempotent, no tick budget)
EXIT_RETRIES = 5                   # re-sends of an exit-policy write
READ_REGISTERS = ("Present Velocity", "Present Position")   # the per-tick sync read block
PRESENT_TOLERANCE_DEG = 0.2       # a present position this close outside a limit counts as at it
PREFETCH_MAX_AGE_S = 0.002         # a read sent with the goals is used if read_present comes this soon
REBOOT_WAIT_S = 2.0                # a rebooted servo answers PING again well within this
WATCHDOG_EXPIRED = 0xFF            # Bus Watchdog (98) reads -1 once it expired (e-Manual)
WATCHDOG_SUSPECT_FRACTION = 0.5    # a servo unheard for this part of its watchdog time may have expired
OPERATING_MODES = {0: "current", 1: "velocity", 3: "position", 4: "extended position",
                   5: "current-based position", 16: "PWM"}


class EmbeddedServer(Protocol):
    """A bus served from inside this process (the emulator behind port `sim`): the driver opens its
    pty, waits for its replies without polling (its thread needs the GIL to answer) and closes it
    with the bus. One that has a `link` (a `transport.ByteLink`: the emulator on virtual time) is
    opened through it instead (`transport.open_link`), and the bus runs on the link's clock."""

    @property
    def port_path(self) -> str | None: ...   # None until it serves
    def close(self) -> None: ...


@dataclass(frozen=True)
class _Found:
    """One servo as `survey()` read it, before anything is written."""

    eeprom: dict[str, int]          # each setting of `_eeprom_settings`, as found
    torque_on: bool
    angle_deg: float


class _Joint:
    """One joint's servo: config, conversions, register map."""

    def __init__(self, config: JointSettings):
        self.config = config
        self.id = config.servo_id
        self.units = JointUnits.of(config)
        self.regs = registers_for(config.model)
        self.last_heard: tuple[float, float, float] | None = None   # (t_s, angle_deg, velocity_dps)
        self.failed_ticks = 0
        self.timed_out_ticks = 0   # of the failed_ticks, those with no reply at all


class HeadBus:
    """The head's two servos on one bus. See the module docstring for the lifecycle."""

    protocol = 2                         # the Dynamixel protocol this class speaks (head_bus1: 1)
    READ_REGISTERS = READ_REGISTERS      # the per-tick read block
    _servo_bus_class: type[ServoBus] = ServoBus

    def __init__(self, head: HeadSettings, *, embedded: EmbeddedServer | None = None):
        """`embedded`: the in-process server to open instead of `head.bus.port` (which is then
        "sim"), closed with this bus; None opens the configured device path. ConfigError when a
        joint's model does not speak this class's protocol (`buses.head_bus_class` picks it)."""
        for joint in (head.pan, head.tilt):
            speaks = protocol_of(joint.model)
            if speaks != self.protocol:
                raise ConfigError(f"joints.{joint.name}.model {joint.model} speaks Dynamixel Protocol {speaks}.0, "
                                  f"not {self.protocol}.0: one bus speaks one protocol", head.source)
        self.head = head
        self._joints = (_Joint(head.pan), _Joint(head.tilt))
        self._by_id = {j.id: j for j in self._joints}
        self._ids = [j.id for j in self._joints]
        self._embedded = embedded
        self._transport: Transport | None = None
        self._clock: Callable[[], float] = time.monotonic   # the transport's once open
        self._bus: ServoBus | None = None
        # Present Velocity + Present Position only (128..135): every byte more in a reply is a
        # byte more to be corrupted and to wait for on the wire; `moving` comes from the velocity.
        self._block = self._joints[0].regs.block(*self.READ_REGISTERS)
        if self._joints[1].regs.block(*self.READ_REGISTERS) != self._block:
            raise ServoError("pan and tilt models have different control tables; one sync read cannot serve both")
        self.counters: dict[int, FaultCounters] = {j.id: FaultCounters() for j in self._joints}
        self._last_good: Reading | None = None
        self._watchdog_armed = False
        self._started = False
        self._wrote = False         # start() or set_torque() wrote to a servo: the exit policy applies
        self._goal_register = self._joints[0].regs["Goal Position"]
        self._watchdog_ms = head.bus.watchdog_ms   # armed time: longer for a slow plan (set_tick_period_s)
        # ((pan_deg, tilt_deg), request) built ahead by prepare_goal_deg
        self._prepared: tuple[tuple[float, float], WriteThenRead] | None = None
        self._last_goal_deg: tuple[float, float] | None = None   # the last goals sent

    # ------------------------------------------------------------------ opening and closing
    def __enter__(self) -> "HeadBus":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def port_path(self) -> str | None:
        return self._transport.path if self._transport else None

    @property
    def embedded(self) -> EmbeddedServer | None:
        """The in-process server this bus talks to (the emulator of port `sim`) until closed, else None."""
        return self._embedded

    @property
    def clock(self) -> Callable[[], float]:
        """Seconds on the bus's time: its transport's clock (time.monotonic on a device, virtual
        time on an emulator in virtual time); the control loop runs on it."""
        return self._clock

    @property
    def sleep(self) -> Callable[[float], None]:
        """Sleeping on the bus's time (time.sleep on a device)."""
        return self._transport.sleep if self._transport is not None else time.sleep

    def _opened(self) -> Transport:
        if self._transport is None:
            raise PortError("the bus is not open (call HeadBus.open() first)")
        return self._transport

    def open(self) -> None:
        """Open the port (exclusive): the embedded server's pty when one was handed over."""
        if self._transport is not None:
            return
        path = self.head.bus.port if self._embedded is None else self._embedded.port_path
        link = getattr(self._embedded, "link", None)
        try:
            if path is None:
                raise PortError("the embedded emulator handed to the bus is not serving (not started, or closed)")
            if link is not None:      # an emulator on virtual time: no pty, its clock
                self._transport = open_link(link, self.head.bus.baud_rate, protocol=self.protocol)
            else:
                self._transport = open_port(path, self.head.bus.baud_rate, protocol=self.protocol)
        except BaseException:
            self._close_embedded()
            raise
        # The embedded emulator answers from a thread of this process: a reader polling without
        # sleeping would hold the GIL it needs to answer.
        self._transport.port.spin_wait = self._transport.port.spin_wait and self._embedded is None
        self._clock = self._transport.clock
        self._bus = self._servo_bus_class(self._transport, names={j.id: j.config.name for j in self._joints},
                                          models={j.id: j.config.model for j in self._joints})
        self._bus.counters = self.counters

    def close(self) -> None:
        """Close the port (and stop the embedded emulator). Idempotent; does not move anything."""
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        self._close_embedded()
        self._started = False
        self._wrote = False

    def _close_embedded(self) -> None:
        if self._embedded is not None:
            self._embedded.close()
            self._embedded = None

    @property
    def servo_bus(self) -> ServoBus:
        if self._bus is None:
            raise PortError("the bus is not open (call HeadBus.open() first)")
        return self._bus

    # ------------------------------------------------------------------ start-up
    def verify_servos(self) -> None:
        """PING each joint's servo; ServoMissingError / ModelMismatchError naming it."""
        bus = self.servo_bus
        with self._opened().patience():
            for joint in self._joints:
                try:
                    number = bus.ping(joint.id, retries=SETUP_RETRIES)
                except ServoTimeoutError as err:
                    raise ServoMissingError(
                        f"no servo answers at ID {joint.id} ({joint.config.name}) on {self._where()}; "
                        f"check power and wiring, or run `pantilt scan` to list the servos that answer",
                        joint.id) from err
                expected = model_number_of(joint.config.model)
                if number != expected:
                    found = model_name_of_number(number, self.protocol) or "an unknown model"
                    raise ModelMismatchError(
                        f"{bus.who(joint.id)} is {found} (model number {number}), but the configuration"
                        f"{self._source()} says {joint.config.model} (model number {expected})", joint.id)

    def survey(self) -> tuple[float, float]:
        """(pan_deg, tilt_deg) where the head is, after every check `start()` makes before it writes:
        both servos answer as the configured models with no hardware error latched, and each joint
        is within its configured limits (ConfigError otherwise: a configuration that does not fit
        the head). Reads only, so a refusal leaves torque, EEPROM and position as they were."""
        pan, tilt = (found.angle_deg for found in self._survey().values())
        return pan, tilt

    def _survey(self) -> dict[int, _Found]:
        self.open()
        self.verify_servos()
        bus = self.servo_bus
        found = {}
        with self._opened().patience():   # both servos read before either is checked or written
            for joint in self._joints:
                read = lambda name: bus.read(joint.id, joint.regs[name], retries=SETUP_RETRIES)
                eeprom = {name: read(name) for name, _ in self._eeprom_settings(joint)}
                found[joint.id] = _Found(eeprom, read("Torque Enable") == 1,
                                         joint.units.ticks_to_deg(read("Present Position")))
        for joint in self._joints:
            self._check_within_limits(joint, found[joint.id])
        return found

    def _check_within_limits(self, joint: _Joint, found: _Found) -> None:
        """ConfigError naming the joint, its servo, where it is and the limit (file:line) it is beyond."""
        c, angle = joint.config, found.angle_deg
        if c.contains(angle, tolerance_deg=PRESENT_TOLERANCE_DEG):
            return
        above = angle > c.max_deg
        key, side, limit_deg = ("max_deg", "above", c.max_deg) if above else ("min_deg", "below", c.min_deg)
        way_out = ("turn it back by hand with its torque off (`pantilt torque off`)" if found.torque_on
                   else "turn it back by hand (its torque is off)")
        raise ConfigError(f"{c.name} (servo {joint.id}) is at {angle:.1f} deg, {side} joints.{c.name}.{key} "
                          f"{limit_deg:g} (limits {c.min_deg:g}..{c.max_deg:g} deg): the configuration does "
                          f"not fit where the head is; nothing was changed on the head. Widen the limit, or "
                          f"{way_out}", self.head.source, dict(self.head.key_lines).get(f"joints.{c.name}.{key}"))

    def start(self) -> None:
        """survey() (reads and every check that can refuse), then configure each servo and hold
        where it is with torque on (module doc)."""
        found = self._survey()
        bus = self.servo_bus
        self._wrote = True
        with self._opened().patience():
            for joint in self._joints:
                self._configure(bus, joint, found[joint.id])
            for joint in self._joints:
                self._hold_here(bus, joint)
        self._watchdog_armed = False
        self._started = True
        self._last_good = None
        self._first_reading()

    def _first_reading(self) -> None:
        """A good reading to fall back on when a later tick fails (several tries: a noisy bus)."""
        with self._opened().patience():
            self.read_fresh(timeout_s=1.0)

    def _eeprom_settings(self, joint: _Joint) -> tuple[tuple[str, int], ...]:
        """(register, value) of every EEPROM setting the driver needs, in writing order."""
        return (("Return Delay Time", 0),
                ("Operating Mode", OPERATING_MODE_POSITION),
                ("Drive Mode", DRIVE_MODE_STREAMING),
                ("Max Position Limit", joint.units.max_limit_ticks),
                ("Min Position Limit", joint.units.min_limit_ticks))

    def _configure(self, bus: ServoBus, joint: _Joint, found: _Found) -> None:
        """Bring one servo to the driver's settings. Torque goes off only when an EEPROM setting
        differs (EEPROM is locked while torque is on): a head that is holding keeps holding (a
        loaded tilt axis would sag or drop). RAM settings are written with torque as it is."""
        regs, sid = joint.regs, joint.id
        write = lambda name, value: bus.write(sid, regs[name], value, retries=SETUP_RETRIES)
        # Read all first (survey), write only what differs (EEPROM write cycles are finite).
        changes = [(name, found.eeprom[name], value) for name, value in self._eeprom_settings(joint)
                   if found.eeprom[name] != value]
        write("Bus Watchdog", 0)            # clears an expired watchdog too (RAM)
        if changes:
            torque_was_on = bus.read(sid, regs["Torque Enable"], retries=SETUP_RETRIES) == 1
            # Worth a line when it cuts the torque of a holding joint (a loaded axis sags meanwhile);
            # a limp servo being set up for the first time is routine.
            log.log(logging.WARNING if torque_was_on else logging.INFO,
                    "pantilt: %s: EEPROM settings differ from the configuration%s; writing %s%s", bus.who(sid),
                    self._source(), ", ".join(f"{name} {found} -> {value}" for name, found, value in changes),
                    "; torque is off while writing, then back on where the joint is" if torque_was_on else "")
            if torque_was_on:
                write("Torque Enable", 0)
            for name, _, value in changes:
                write(name, value)
        write("Profile Acceleration", 0)    # 0 = no ramp: follow each streamed goal directly ...
        write("Profile Velocity", self._profile_velocity(joint))   # ... but never faster than the joint may go
        # With no profile the servo moves at up to its Velocity Limit: below the joint's planned
        # maximum, the head would lag the plan.
        limit_dps = abs(joint.units.velocity_to_dps(bus.read(sid, regs["Velocity Limit"], retries=SETUP_RETRIES)))
        if limit_dps < joint.config.max_velocity_dps:
            log.warning("pantilt: warning: %s: the servo's Velocity Limit is %.0f deg/s, below max_velocity_dps "
                        "%.0f%s: the joint will lag fast moves", bus.who(sid), limit_dps,
                        joint.config.max_velocity_dps, self._source())

    @staticmethod
    def _profile_velocity(joint: _Joint) -> int:
        """Profile Velocity: the servo's own speed cap, the hardware net under the controller's step
        clamp. Drive Mode bit 2 is 0 (velocity-based profile, `DRIVE_MODE_STREAMING`), so its unit
        is the velocity unit (0.229 rpm = 1.374 deg/s on every X-series model, e-Manual; the model
        file's Goal/Present Velocity unit), rounded up. `PROFILE_VELOCITY_MARGIN` above
        max_velocity_dps: a goal that moves at the joint's top speed must still be caught within
        its tick (the goal reaches the servo a bus time after it was sent, and Present Position
        lags it), else the joint trails the plan by a growing following error."""
        cap_dps = PROFILE_VELOCITY_MARGIN * joint.config.max_velocity_dps
        units = math.ceil(cap_dps / joint.units.model.velocity_dps_per_unit)
        return min(max(units, 1), PROFILE_VELOCITY_MAX)

    def _hold_here(self, bus: ServoBus, joint: _Joint) -> None:
        """Torque on, holding where the joint is. A servo already holding is left exactly as it is
        (its goal is where it holds: rewriting the goal as the present position would let a loaded
        axis creep by its following error at every start); otherwise goal = present position, then
        torque on, so that enabling torque never makes a joint jump."""
        regs, sid = joint.regs, joint.id
        present = bus.read(sid, regs["Present Position"], retries=SETUP_RETRIES)
        angle = joint.units.ticks_to_deg(present)
        torque_on = bus.read(sid, regs["Torque Enable"], retries=SETUP_RETRIES) == 1
        if not joint.config.contains(angle, tolerance_deg=PRESENT_TOLERANCE_DEG):
            # survey() refused this before anything was written; here the joint moved since (a
            # limp axis sagging while its EEPROM was written): torque on would hold it out there.
            c = joint.config
            raise MotionError(f"{c.name} (servo {sid}) moved to {angle:.1f} deg during start-up, outside its "
                              f"limits {c.min_deg:g}..{c.max_deg:g} deg{self._source()}; not holding it there")
        if torque_on:
            return
        goal = min(max(present, joint.units.min_limit_ticks), joint.units.max_limit_ticks)
        bus.write(sid, regs["Goal Position"], goal, retries=SETUP_RETRIES)
        bus.write(sid, regs["Torque Enable"], 1, retries=SETUP_RETRIES)

    # ------------------------------------------------------------------ streaming
    def write_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        """One SYNC_WRITE of both Goal Positions. LimitError if an angle is outside its joint limits."""
        prepared, self._prepared = self._prepared, None
        self._last_goal_deg = (pan_deg, tilt_deg)
        if prepared is not None and prepared[0] == (pan_deg, tilt_deg):
            request = prepared[1]
        else:
            request = self._goal_request(pan_deg, tilt_deg)
        if self.head.bus.watchdog_ms and self._watchdog_needs_arming():
            self._arm_watchdog()
        # The tick's read goes out with the goals (one write): read_present() collects its replies.
        self.servo_bus.send_request(request)

    def prepare_goal_deg(self, pan_deg: float, tilt_deg: float) -> None:
        """Build the packet of the next `write_goal_deg(pan_deg, tilt_deg)` now (the control loop
        calls it while a tick's replies are on the wire). Nothing is sent; goals outside the
        limits are left to `write_goal_deg` to refuse."""
        try:
            self._prepared = ((pan_deg, tilt_deg), self._goal_request(pan_deg, tilt_deg))
        except LimitError:
            self._prepared = None

    def _goal_request(self, pan_deg: float, tilt_deg: float) -> WriteThenRead:
        goals = self._goal_ticks(pan_deg, tilt_deg)
        return self.servo_bus.write_then_read_request(self._goal_register, goals, self._block, self._ids)

    def _goal_ticks(self, pan_deg: float, tilt_deg: float) -> dict[int, int]:
        """Servo ID -> goal position in ticks; LimitError for a goal outside a joint's limits (a
        bug upstream: it is never clamped, never sent)."""
        goals = {}
        for joint, angle in zip(self._joints, (pan_deg, tilt_deg)):
            c = joint.config
            if not (math.isfinite(angle) and c.contains(angle)):
                raise LimitError(f"{c.name} goal {angle:.4f} deg is outside the {c.name} limits "
                                 f"{c.min_deg:g}..{c.max_deg:g} deg{self._source()}; refusing to send it")
            goals[joint.id] = joint.units.goal_ticks(angle)
        return goals

    def set_tick_period_s(self, period_s: float) -> None:
        """The control loop streams a goal every `period_s`: the Bus Watchdog is armed for at least
        WATCHDOG_TICKS of them (it would otherwise expire between the ticks of a slow plan and stop
        the servos mid-step), within the register's range."""
        wanted_ms = max(self.head.bus.watchdog_ms, WATCHDOG_TICKS * period_s * 1000.0)
        units = min(WATCHDOG_MAX_UNITS, math.ceil(wanted_ms / WATCHDOG_UNIT_MS - 1e-9))
        if units * WATCHDOG_UNIT_MS != self._watchdog_ms:
            self._watchdog_ms = units * WATCHDOG_UNIT_MS
            self._watchdog_armed = False       # the next goal re-arms it with the new time

    def _watchdog_needs_arming(self) -> bool:
        # Re-arm after a silence long enough for the watchdog to have expired (a stalled process):
        # an expired watchdog makes the servos ignore goals until it is cleared.
        silent_s = self._clock() - self.servo_bus.last_tx_s
        return not self._watchdog_armed or silent_s >= self._watchdog_ms / 1000.0

    def _arm_watchdog(self) -> None:
        # SYNC_WRITE (no reply to lose on a noisy bus); 0 first clears an expired watchdog.
        bus = self.servo_bus
        units = self._watchdog_ms // WATCHDOG_UNIT_MS
        reg = self._joints[0].regs["Bus Watchdog"]
        bus.sync_write(reg, {j.id: 0 for j in self._joints})
        bus.sync_write(reg, {j.id: units for j in self._joints})
        self._watchdog_armed = True

    def _retry_need_s(self, servos: int) -> float:
        """Time a sync read of `servos` servos needs to be answered, s: its request and replies on
        the wire plus one port latency (not its worst-case timeout, 2 latencies + 2 ms more: the
        retry's wait is cut at the tick's deadline instead, so a retry is not skipped because a
        reply that usually takes ~0.5 ms would be allowed 4)."""
        port = self._opened().port
        packet_bytes = (11 + self._block.length) * servos + 14 + servos
        return (port.tx_time_per_byte * packet_bytes + port.latency_ms) / 1000.0

    def read_present(self, deadline_s: float | None = None) -> Reading:
        """One SYNC_READ of both servos; servos whose reply timed out or came back corrupt are
        read again (up to `bus.retries` times) while there is time before `deadline_s`
        (the bus's `clock`; default: one control period from now).

        A tick that still lacks a servo returns its last good values, `stale=True` and its ID in
        `stale_ids`; after `bus.max_consecutive_failures` failed ticks in a row of one servo, its
        ServoTimeoutError / ServoCorruptError is raised, naming it and what was last heard.
        An alert bit in a reply raises ServoHardwareError.
        """
        bus = self.servo_bus
        now_s = self._clock()
        if deadline_s is None:
            deadline_s = now_s + 1.0 / self.head.motion.control_rate_hz
        sent_s = bus.read_outstanding_since_s
        if sent_s is not None and now_s - sent_s <= PREFETCH_MAX_AGE_S:
            got, failed = bus.collect_sync_read(deadline_s)   # sent with the goals by write_goal_deg
            if not failed:                                # the usual tick: both answered at once
                return self._good_tick(got)
        else:
            got, failed = bus.sync_read(self._block, self._ids, deadline_s=deadline_s)
        replies: dict = {}
        failures: dict = {}
        pending = list(self._ids)
        for attempt in range(self.head.bus.retries + 1):
            if attempt:
                got, failed = bus.sync_read(self._block, pending, deadline_s=deadline_s)
            replies.update(got)
            for sid, err in failed.items():
                if err is not None or sid not in failures:
                    failures[sid] = err
            for sid in got:
                failures.pop(sid, None)
            if not failures:
                break
            if self._clock() + self._retry_need_s(len(failures)) > deadline_s:
                break
            # Unknowns first: a servo that times out swallows the replies after its own.
            pending = sorted(failures, key=lambda sid: failures[sid] is not None)
            for sid in pending:
                self.counters[sid].retries += 1
        if failures:
            self._heard(replies)
            return self._failed_tick(failures, replies)
        return self._good_tick(replies)

    def _good_tick(self, replies: dict) -> Reading:
        self._heard(replies)
        reading = self._reading(replies, stale=False)
        self._last_good = reading
        return reading

    def _heard(self, replies: dict) -> None:
        """Note what each servo that answered said; its alert bit raises ServoHardwareError, an
        expired Bus Watchdog after a silence ServoWatchdogError."""
        silent_s = self._note_heard(replies)
        for sid, (_, alert) in replies.items():
            if alert:
                raise self.servo_bus.hardware_error(sid)
            self._by_id[sid].failed_ticks = self._by_id[sid].timed_out_ticks = 0
        if self._watchdog_armed and self.head.bus.watchdog_ms:
            suspect_s = WATCHDOG_SUSPECT_FRACTION * self._watchdog_ms / 1000.0
            for sid, silence_s in silent_s.items():
                if silence_s >= suspect_s:
                    self._check_watchdog(sid, silence_s)

    def _check_watchdog(self, servo_id: int, silence_s: float) -> None:
        """If the servo's Bus Watchdog expired (it heard nothing for its time): re-armed when the
        servo stood where it is told to be (holding, or the plan's last goal), so nothing jumps;
        ServoWatchdogError otherwise (the plan moved on while it stood)."""
        bus, joint = self.servo_bus, self._by_id[servo_id]
        try:
            value = bus.read(servo_id, joint.regs["Bus Watchdog"], retries=self.head.bus.retries, alert_ok=True)
        except (ServoTimeoutError, ServoCorruptError):
            return      # no answer now: the failure count and the following-error check go on
        if value != WATCHDOG_EXPIRED:
            return
        assert joint.last_heard is not None, "the watchdog is checked on a servo the loop has heard"
        angle_deg = joint.last_heard[1]
        goal_deg = angle_deg if self._last_goal_deg is None else self._last_goal_deg[self._joints.index(joint)]
        if abs(angle_deg - goal_deg) <= self.head.motion.settle_tolerance_deg:
            log.warning("pantilt: warning: %s: its Bus Watchdog (%d ms) expired while the bus was silent for "
                        "%.2f s; it stood at its goal, re-armed", bus.who(servo_id), self._watchdog_ms, silence_s)
            self._arm_watchdog()
            return
        raise ServoWatchdogError(
            f"{bus.who(servo_id)}: its Bus Watchdog ({self._watchdog_ms} ms) expired while the bus was silent "
            f"for {silence_s:.2f} s (a stalled bus or emulator); the servo stopped at {angle_deg:.1f} deg, "
            f"{abs(angle_deg - goal_deg):.1f} deg from its goal, and refuses goals; stopped the move (the exit "
            f"policy clears the watchdog)", servo_id)

    def lag_cause(self, servo_id: int) -> str:
        """Why a servo may not follow its goals, as read from it (a few READs; used after a
        following error): its Bus Watchdog expired, a hardware error, torque off, or else an
        obstruction or overload."""
        joint, bus = self._by_id[servo_id], self.servo_bus
        try:
            read = lambda name: bus.read(servo_id, joint.regs[name], retries=SETUP_RETRIES, alert_ok=True)
            watchdog, bits, torque = read("Bus Watchdog"), read("Hardware Error Status"), read("Torque Enable")
        except (ServoError, PortError) as err:
            return f"unknown (it did not answer the check: {err})"
        if watchdog == WATCHDOG_EXPIRED:
            return (f"its Bus Watchdog expired (it heard nothing for {self._watchdog_ms} ms: a stalled bus or "
                    f"controller) and it refuses goals until the watchdog is cleared")
        if bits:
            return f"a hardware error ({', '.join(hardware_error_names(bits))}); run `pantilt reboot {servo_id}`"
        if torque != 1:
            return "its torque is off (switched off by something other than this controller)"
        return ("an obstruction or overload (the joint is blocked or its load too heavy), or its Velocity "
                "Limit is below the planned speed")

    def read_fresh(self, timeout_s: float = 0.5) -> Reading:
        """A reading that is not stale, re-reading for up to `timeout_s` (before planning a move,
        when one stale reading must not stop it). Raises the servo's error if none comes."""
        deadline = self._clock() + timeout_s
        while True:
            try:
                reading = self.read_present(deadline_s=self._clock() + 0.05)
                if not reading.stale:
                    return reading
                missing = reading.stale_ids
                if self._clock() > deadline:
                    who = ", ".join(self.servo_bus.who(i) for i in missing) or "the servos"
                    raise ServoTimeoutError(f"no fresh reading from {who} within {timeout_s:g} s",
                                            missing[0] if missing else None)
            except (ServoTimeoutError, ServoCorruptError):
                if self._clock() > deadline:
                    raise

    def _reading(self, replies: dict, stale: bool) -> Reading:
        """A Reading of both joints, after `_note_heard(replies)`."""
        values = []
        moving = False
        for joint in self._joints:
            if joint.id in replies:
                assert joint.last_heard is not None
                _, angle_deg, velocity_dps = joint.last_heard     # just noted, in degrees
                values.append((angle_deg, velocity_dps))
                moving = moving or velocity_dps != 0.0
            else:
                values.append(self._latest_of(joint))
        (pan, pan_v), (tilt, tilt_v) = values
        if stale and self._last_good is not None:
            moving = self._last_good.moving or moving
        missing = tuple(j.id for j in self._joints if j.id not in replies) if stale else ()
        return Reading(pan, tilt, pan_v, tilt_v, moving, stale, self._clock(), missing)

    def _latest_of(self, joint: _Joint) -> tuple[float, float]:
        """(angle_deg, velocity_dps) last heard from `joint` since start (NaN: never): a stale
        reading keeps each silent servo's latest value, not the last tick both answered."""
        if joint.last_heard is None or self._last_good is None:
            return (math.nan, math.nan)
        _, angle_deg, velocity_dps = joint.last_heard
        return (angle_deg, velocity_dps)

    def last_heard_deg(self) -> tuple[float | None, float | None]:
        """(pan_deg, tilt_deg) as last read back (None: not heard yet); for a display in another thread."""
        heard = [joint.last_heard for joint in self._joints]
        return tuple(None if h is None else h[1] for h in heard)   # type: ignore[return-value]

    def _note_heard(self, replies: dict) -> dict[int, float]:
        """Note each reply as its servo's last heard values; {servo ID: seconds unheard before it}."""
        now = self._clock()
        silent_s = {}
        for sid, (data, _) in replies.items():
            joint = self._by_id[sid]
            if joint.last_heard is not None:
                silent_s[sid] = now - joint.last_heard[0]
            joint.last_heard = (now, joint.units.ticks_to_deg(data["Present Position"]),
                                self._velocity_dps(joint, data))
        return silent_s

    def _velocity_dps(self, joint: _Joint, data: dict) -> float:
        """A reply's joint velocity, deg/s (Protocol 2.0: Present Velocity)."""
        return joint.units.velocity_to_dps(data["Present Velocity"])

    def _failed_tick(self, failures: dict, replies: dict) -> Reading:
        """Count the tick against each servo to blame; raise once one reached the limit."""
        limit = self.head.bus.max_consecutive_failures
        silence_min_s = SILENCE_MIN_S if replies else BUS_SILENCE_MIN_S
        for sid, err in failures.items():
            if err is None:     # not heard, but not known to be its fault either
                continue
            joint = self._by_id[sid]
            joint.failed_ticks += 1
            joint.timed_out_ticks += isinstance(err, ServoTimeoutError)
            if joint.failed_ticks >= limit and self._silent_s(joint) >= silence_min_s:
                raise self._run_error_type(joint, err)(
                    f"{self.servo_bus.who(sid)} stopped answering: {joint.failed_ticks} control ticks in a "
                    f"row failed (last: {err}); {self._last_heard_text(joint)}", sid) from err
        if self._last_good is None:
            first = next((err for err in failures.values() if err is not None), None)
            raise first or ServoTimeoutError("no reply to the first read", next(iter(failures)))
        return self._reading(replies, stale=True)

    @staticmethod
    def _run_error_type(joint: _Joint, last: ServoError) -> type[ServoError]:
        """The kind of a run of failed ticks: a timeout when most were silent (a servo unplugged
        mid-reply, or a fragment read on a loaded machine, may end the run with a corrupt one)."""
        if not isinstance(last, ServoTimeoutError) and 2 * joint.timed_out_ticks >= joint.failed_ticks:
            return ServoTimeoutError
        return type(last)

    def _silent_s(self, joint: _Joint) -> float:
        """Seconds since `joint` last answered (inf: never)."""
        return math.inf if joint.last_heard is None else self._clock() - joint.last_heard[0]

    def _last_heard_text(self, joint: _Joint) -> str:
        if joint.last_heard is None:
            return "never heard from it since the bus was opened"
        t_s, angle, velocity = joint.last_heard
        return (f"last heard {self._clock() - t_s:.3f} s ago at {angle:.2f} deg, "
                f"{velocity:.1f} deg/s")

    def consecutive_failures(self) -> dict[int, int]:
        """Failed ticks in a row, per servo ID (0 after a good tick)."""
        return {j.id: j.failed_ticks for j in self._joints}

    # ------------------------------------------------------------------ torque, exit, status
    def set_torque(self, on: bool) -> None:
        """Torque on (goal set to the present position first: no jump) or off, for both joints.
        On is refused (ConfigError, nothing written) when a joint is outside its configured limits."""
        if on:
            self._survey()
        else:
            self.verify_servos()    # letting go is never refused
        bus = self.servo_bus
        self._wrote = True
        with self._opened().patience():
            for joint in self._joints:
                if on:
                    self._hold_here(bus, joint)
                else:
                    bus.write(joint.id, joint.regs["Bus Watchdog"], 0, retries=SETUP_RETRIES, alert_ok=True)
                    bus.write(joint.id, joint.regs["Torque Enable"], 0, retries=SETUP_RETRIES, alert_ok=True)
        self._watchdog_armed = False

    def apply_exit_policy(self) -> None:
        """Per joint `on_exit`: hold (torque stays on at the last goal) or torque_off; watchdog off.

        Every servo is tried; the first failure is raised afterwards. Nothing is written when this
        session has written nothing (a refused start): a refusal changes nothing on the head.
        """
        if not self._wrote:
            return
        bus = self.servo_bus
        first: BaseException | None = None
        with self._opened().patience():
            for joint in self._joints:
                # Persistent: this runs after faults too, on a bus that may be noisy; but a servo
                # just given up on for silence gets one try, not the patient retries.
                retries = 0 if joint.failed_ticks >= self.head.bus.max_consecutive_failures else EXIT_RETRIES
                try:
                    bus.write(joint.id, joint.regs["Bus Watchdog"], 0, retries=retries, alert_ok=True)
                    if joint.config.on_exit == "torque_off":
                        bus.write(joint.id, joint.regs["Torque Enable"], 0, retries=retries, alert_ok=True)
                except (ServoError, PortError) as err:
                    first = first or err
        self._watchdog_armed = False
        if first is not None:
            raise first

    def status(self) -> list[ServoStatus]:
        """Each joint's servo as it is now (reads only; changes nothing)."""
        bus = self.servo_bus
        out = []
        with self._opened().patience():
            for joint in self._joints:
                out.append(self._status_of(bus, joint))
        return out

    def _status_of(self, bus: ServoBus, joint: _Joint) -> ServoStatus:
        regs, sid, c = joint.regs, joint.id, joint.config
        try:
            number = bus.ping(sid, retries=SETUP_RETRIES)
        except ServoTimeoutError:
            return ServoStatus(c.name, sid, c.model, answering=False, counters=self.counters[sid].as_dict())
        reported = model_name_of_number(number)
        info: dict[str, Any] = dict(model_number=number, reported_model=reported, counters=self.counters[sid].as_dict())
        read = lambda block: bus.read_block(sid, block, retries=SETUP_RETRIES, alert_ok=True)[0]
        firmware = read(regs.block("Firmware Version"))["Firmware Version"]
        state = read(regs.block("Torque Enable", "Hardware Error Status"))
        if reported != c.model:  # another table: only what every model shares
            return ServoStatus(c.name, sid, c.model, True, firmware=firmware, **info)
        live = read(regs.block("Present Velocity", "Present Position", "Present Input Voltage",
                               "Present Temperature"))
        bits = state["Hardware Error Status"]
        mode = read(regs.block("Operating Mode"))["Operating Mode"]
        watchdog = read(regs.block("Bus Watchdog"))["Bus Watchdog"]
        limits = read(regs.block("Max Position Limit", "Min Position Limit"))
        limits_deg = sorted(joint.units.ticks_to_deg(limits[name]) for name in ("Min Position Limit",
                                                                               "Max Position Limit"))
        return ServoStatus(
            c.name, sid, c.model, True, firmware=firmware,
            torque_on=bool(state["Torque Enable"]),
            angle_deg=joint.units.ticks_to_deg(live["Present Position"]),
            velocity_dps=joint.units.velocity_to_dps(live["Present Velocity"]),
            temperature_c=temperature_degc(live["Present Temperature"]),
            voltage_v=voltage_v(live["Present Input Voltage"]),
            hardware_error_bits=bits, hardware_errors=hardware_error_names(bits),
            operating_mode=OPERATING_MODES.get(mode, str(mode)), watchdog=_watchdog_state(watchdog),
            position_limits_deg=(round(limits_deg[0], 2), round(limits_deg[1], 2)), **info)

    def reboot(self, servo_id: int) -> None:
        """REBOOT one servo (clears a latched hardware error; torque comes back off), then wait
        until it answers PING again."""
        bus = self.servo_bus
        with self._opened().patience():
            try:
                bus.reboot(servo_id)
            except ServoTimeoutError as err:
                raise ServoMissingError(f"no servo answers at ID {servo_id} on {self._where()}", servo_id) from err
            deadline = self._clock() + REBOOT_WAIT_S
            while True:
                try:
                    bus.ping(servo_id)
                    break
                except (ServoTimeoutError, ServoCorruptError):
                    if self._clock() > deadline:
                        raise ServoMissingError(f"{bus.who(servo_id)} did not answer again within "
                                                f"{REBOOT_WAIT_S:g} s of REBOOT", servo_id) from None
                    self.sleep(0.02)
        if servo_id in self._by_id:
            self._watchdog_armed = False
            self._started = False

    # ------------------------------------------------------------------ message helpers
    def _where(self) -> str:
        port = self.head.bus.port
        shown = f"the embedded simulated bus ({self.port_path})" if self._embedded is not None else port
        return f"{shown} at {self.head.bus.baud_rate} baud"

    def _source(self) -> str:
        return f" ({self.head.source})" if self.head.source else ""


def _watchdog_state(value: int) -> str:
    """Bus Watchdog register -> "off", "expired" or the armed time ("100 ms")."""
    if value == WATCHDOG_EXPIRED:
        return "expired"
    return f"{value * WATCHDOG_UNIT_MS} ms" if value else "off"
