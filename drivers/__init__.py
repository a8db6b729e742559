"""The Dynamixel driver, on the official dynamixel-sdk. One job per module:

    control_table  the servo models and their `.model` control-table files (bundled with the SDK)
    registers      register addresses, sizes and signs by name; contiguous read blocks
    units          ticks <-> degrees and velocity units: the only place raw positions exist
    transport      opening a port exclusively; packet timeouts per port, adapted to reply times
    servo_bus      instructions, with SDK result codes turned into exceptions (the one place)
    head_bus       HeadBus: the pan-tilt head in degrees (start-up, streaming, faults, exit)
    scan           which servos answer on a bus
"""
