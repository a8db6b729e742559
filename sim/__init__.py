"""Emulated Dynamixel Protocol 2.0 bus on a pseudo-terminal.

Layers, one job each: `protocol` (pure codec: CRC, stuffing, decode/encode) -> `control_table`
(registers from the SDK's .model files) -> `profile` (motion, pure) -> `servo` (one servo's
registers, rules, motion, errors) -> `dispatch` (instructions -> status packets) -> `bus` (pty,
thread, timing, faults from `faults`). The controller builds one from a head configuration
(`pantilt.controller.runtime.sim_factory`: the port `sim`, `pantilt sim`).

This package imports nothing from `pantilt.controller` or `pantilt.drivers` (tests/test_layers.py
holds it to that): it is an independent check of the driver, so its own copies of the CRC, the
control tables, the timer slack and its own error (`faults.FaultSpecError`) are deliberate. A
driver bug shared with the emulator would pass every test.

    from pantilt.sim.bus import SimBus
    from pantilt.sim.servo import ServoSpec
    with SimBus([ServoSpec(1), ServoSpec(2, "XL430-W250")]) as bus:
        ...  # PortHandler(bus.port_path) from dynamixel-sdk talks to it; bus.servo(1) for test hooks
"""
