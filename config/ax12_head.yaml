# pantilt head configuration: a pan-tilt turret of two AX-12A servos (PhantomX pan-tilt style,
# Bioloid builds), Dynamixel Protocol 1.0. See config/pantilt.yaml for what every key means;
# this file lists what differs from it. Use it with `pantilt COMMAND --config config/ax12_head.yaml`.
#
# AX-12A: 1023 positions over 300 deg (0.29 deg each), 512 = centre, so each joint reaches
# +-150 deg around its zero; no Bus Watchdog, no REBOOT (power-cycle instead). MX-28/64/106 on
# 1.0 firmware work the same way (model: MX-28, zero_offset_ticks: 2048, 360 deg).

bus:
  # `sim` = an emulated AX-12A bus started inside the command; or /dev/ttyUSB0 (U2D2, USB2AX, ...).
  port: sim
  # AX-12A factory default: 1 Mbps (Baud Rate register 1). One of 9600, 57600, 115200, 1000000.
  baud_rate: 1000000
  # Dynamixel protocol version: 1 for AX / MX 1.0 servos (2 = X-series). One bus, one protocol.
  protocol: 1
  retries: 2
  max_consecutive_failures: 5

motion:
  # Two AX reads per tick (no sync read on AX): 100 Hz leaves plenty of margin at 1 Mbps.
  control_rate_hz: 100.0
  speed_dps: 45.0
  accel_dps2: 180.0
  approach_speed_dps: 30.0
  settle_tolerance_deg: 0.5
  settle_timeout_s: 2.0

joints:
  pan:
    servo_id: 1
    model: AX-12A
    # Raw position meaning 0 deg: the AX centre.
    zero_offset_ticks: 512
    direction: 1
    # The AX-12A range around its centre: 0..1023 is -150..+150 deg.
    min_deg: -150.0
    max_deg: 150.0
    # AX-12A no-load speed is 59 rpm (354 deg/s) at 12 V; keep well below it under load.
    # Written to the servo's Moving Speed, so it holds between control ticks too.
    max_velocity_dps: 180.0
    max_accel_dps2: 720.0
    on_exit: hold
  tilt:
    servo_id: 2
    model: AX-12A
    zero_offset_ticks: 512
    direction: 1
    min_deg: -90.0
    max_deg: 90.0
    max_velocity_dps: 180.0
    max_accel_dps2: 720.0
    on_exit: hold
