"""Emulated Dynamixel Protocol 2.0 bus on a pseudo-terminal.

Layers, one job each: `protocol` (pure codec: CRC, stuffing, decode/encode) -> `control_table`
(registers from the SDK's .model files) -> `profile` (motion, pure) -> `servo` (one servo's
registers, rules, motion, errors) -> `dispatch` (instructions -> status packets) -> `bus` (pty,
thread, timing, faults from `faults`). `embedded.start_embedded_bus(head)` builds one from a config.

    from pantilt.sim.bus import SimBus
    from pantilt.sim.servo import ServoSpec
    with SimBus([ServoSpec(1), ServoSpec(2, "XL430-W250")]) as bus:
        ...  # PortHandler(bus.port_path) from dynamixel-sdk talks to it; bus.servo(1) for test hooks
"""
