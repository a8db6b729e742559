"""Protocol 1.0 control-loop benchmark: an AX-12A (or MX-28) head, the raw SDK loop a user would
write vs the pantilt loop, on the same emulator.

Run: .venv/bin/python benchmarks/protocol1.py [--seconds S] [--model AX-12A|MX-28]

The emulator runs as its own `pantilt sim --config ...` process (Protocol 1.0 servos), so the CPU
is the controller's alone. Prints (a) cycles/s of a bare loop written with the SDK's Protocol 1.0
API (GroupSyncWrite of Goal Position, then read2ByteTxRx of Present Position per servo: AX has no
sync or bulk read), (b) cycles/s of the pantilt loop (plan sample -> SYNC_WRITE goal + Moving Speed
-> READ (AX) / BULK_READ (MX) of position + speed -> trace row), their ratio (goal >= 1.0);
then, with the emulator's wire timing at 1 Mbps, both against what their bytes allow.

Both loops run after pantilt has started the servos (Return Delay Time 0: with the factory 500 us
per reply the raw loop would pay 1 ms a cycle that has nothing to do with its code).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncWrite, PacketHandler, PortHandler

sys.path.insert(0, os.path.dirname(__file__))
from control_loop import SimProcess, pantilt_unpaced_cycles_per_s  # noqa: E402 - the benchmark next door

from pantilt.controller.settings.head_file import load_config  # noqa: E402

ADDR_TORQUE, ADDR_GOAL, ADDR_PRESENT = 24, 30, 36      # AX / MX (1.0) control table
BAUD = 1_000_000
AX_CONFIG = os.path.join(os.path.dirname(__file__), "..", "config", "ax12_head.yaml")

# bytes on the wire per cycle for 2 servos (FF FF ID LEN INST/ERR ... CHECKSUM)
# SYNC_WRITE = 8 + n x (1 + data); READ = 8; a status of k bytes = 6 + k; BULK_READ = 7 + 3 n
RAW_BYTES = (8 + 2 * 3) + 2 * (8 + 8)          # SYNC_WRITE goals (2 bytes); READ + status of 2, each
AX_BYTES = (8 + 2 * 5) + 2 * (8 + 10)          # SYNC_WRITE goal + speed (4 bytes); READ + status of 4, each
MX_BYTES = (8 + 2 * 5) + (7 + 2 * 3) + 2 * 10  # SYNC_WRITE goal + speed; one BULK_READ; 2 statuses of 4


def head_config(model: str, path: str):
    head = load_config(AX_CONFIG).with_bus(port=path)
    if model.startswith("MX"):
        joint = lambda j: dataclasses.replace(j, model=model, zero_offset_ticks=2048)
        head = dataclasses.replace(head, pan=joint(head.pan), tilt=joint(head.tilt))
    return head


def write_config(model: str, tmp: str) -> str:
    """A config file for `pantilt sim` serving `model`."""
    text = open(AX_CONFIG, encoding="utf-8").read()
    if model.startswith("MX"):
        text = text.replace("model: AX-12A", f"model: {model}")
        text = text.replace("zero_offset_ticks: 512", "zero_offset_ticks: 2048")
    path = os.path.join(tmp, "head.yaml")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)
    return path


def raw_sdk_cycles_per_s(path: str, seconds: float, centre: int) -> float:
    """The loop a user would write with the SDK's Protocol 1.0 API."""
    port, packet = PortHandler(path), PacketHandler(1.0)
    port.openPort()
    port.setBaudRate(BAUD)
    for servo_id in (1, 2):
        packet.write1ByteTxRx(port, servo_id, ADDR_TORQUE, 1)
    writer = GroupSyncWrite(port, packet, ADDR_GOAL, 2)
    goal = [centre & 0xFF, centre >> 8]
    cycles, end_s = 0, time.monotonic() + seconds
    while time.monotonic() < end_s:
        writer.clearParam()
        writer.addParam(1, goal)
        writer.addParam(2, goal)
        writer.txPacket()
        for servo_id in (1, 2):
            _, result, _ = packet.read2ByteTxRx(port, servo_id, ADDR_PRESENT)
            if result != COMM_SUCCESS:
                break
        cycles += 1
    port.closePort()
    return cycles / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--pairs", type=int, default=5, help="interleaved raw/pantilt runs (default 5)")
    parser.add_argument("--model", default="AX-12A", choices=("AX-12A", "AX-18A", "MX-28", "MX-64", "MX-106"))
    args = parser.parse_args()
    centre = 2048 if args.model.startswith("MX") else 512
    ours_bytes = MX_BYTES if args.model.startswith("MX") else AX_BYTES
    with tempfile.TemporaryDirectory() as tmp:
        config = write_config(args.model, tmp)
        for extra in ((), ("--wire-timing",)):
            with SimProcess("--config", config, *extra) as sim:
                head = head_config(args.model, sim.path)
                pantilt_unpaced_cycles_per_s(head, 0.5)           # warm-up (and Return Delay Time 0)
                raw_sdk_cycles_per_s(sim.path, 0.5, centre)
                raw, ours, ratios = [], [], []
                for _ in range(args.pairs):
                    raw.append(raw_sdk_cycles_per_s(sim.path, args.seconds / 2, centre))
                    ours.append(pantilt_unpaced_cycles_per_s(head, args.seconds / 2))
                    ratios.append(ours[-1] / raw[-1])
                label = "wire timing 1 Mbps" if extra else "no wire timing    "
                print(f"{args.model} {label}: raw SDK {statistics.median(raw):6.0f} cycles/s, pantilt "
                      f"{statistics.median(ours):6.0f} cycles/s, ratio {statistics.median(ratios):.2f} "
                      f"(pairs: {', '.join(f'{r:.2f}' for r in ratios)}; goal >= 1.0)")
                if extra:
                    raw_allowed, ours_allowed = BAUD / 10 / RAW_BYTES, BAUD / 10 / ours_bytes
                    print(f"  bytes allow: raw {RAW_BYTES} bytes/cycle -> {raw_allowed:.0f} cycles/s "
                          f"({100 * statistics.median(raw) / raw_allowed:.0f} % reached); pantilt {ours_bytes} "
                          f"bytes/cycle -> {ours_allowed:.0f} cycles/s "
                          f"({100 * statistics.median(ours) / ours_allowed:.0f} % reached)")


if __name__ == "__main__":
    main()
