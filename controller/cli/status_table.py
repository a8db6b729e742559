"""The table `pantilt status` prints, of local `ServoStatus`es or a served head's status document
alike (`commands/status.py`, `commands/remote.py`)."""
from __future__ import annotations


def status_table(statuses) -> str:
    """The servos as an aligned table, one row each (a servo that did not answer, or answered as
    another model, fills the columns it cannot with "-")."""
    header = ("ID", "joint", "model", "fw", "torque", "angle_deg", "vel_dps", "temp_C", "volt_V",
              "hw_error", "mode", "watchdog", "limits_deg", "retries", "crc", "timeouts")
    rows: list[tuple[str, ...]] = [header]
    for s in statuses:
        counters = (str(s.counters.get("retries", 0)), str(s.counters.get("crc_errors", 0)),
                    str(s.counters.get("timeouts", 0)))
        if not s.answering:
            rows.append((str(s.servo_id), s.joint, s.model, "-", "no reply", *["-"] * 8, *counters))
            continue
        if not s.model_ok:
            rows.append((str(s.servo_id), s.joint, f"{s.reported_model or s.model_number} (!)", str(s.firmware),
                         *["-"] * 9, *counters))
            continue
        rows.append((str(s.servo_id), s.joint, s.model, str(s.firmware), "on" if s.torque_on else "off",
                     f"{s.angle_deg:.2f}", f"{s.velocity_dps:.1f}", f"{s.temperature_c:.0f}",
                     f"{s.voltage_v:.1f}", ",".join(s.hardware_errors) or "none",
                     s.operating_mode.replace(" ", "-"), s.watchdog.replace(" ", ""),
                     f"{s.position_limits_deg[0]:g}..{s.position_limits_deg[1]:g}", *counters))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows)
