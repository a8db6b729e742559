"""Property: a random sequence file (poses, inline and relative moves, waits, nested repeats, speeds,
accelerations, rates; moves over the zenith and across pan = +-180 deg) on a random head is either
refused with a located SequenceError / TargetError, or planned into a commanded stream that

  * stays within both joints' limits at every sample,
  * never steps faster than a joint's velocity limit, nor changes its step faster than the joint's
    acceleration limit (finite differences of the stream as the servo sees it, at rest before and after,
    with one servo tick, 0.088 deg, of quantisation allowed per step),
  * ends every joint-angle move on its target and every relative move at start + offset (expected ends
    are computed here by walking the generated steps, not read from the planner), and points every
    look-at move's boresight at its point.

The sequences are generated as YAML text and go through the real reader (`load_sequence_text`) and the
sequence planner (`plan_sequence`), exactly as `pantilt run` uses them.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pantilt.controller.errors import SequenceError, TargetError
from pantilt.controller.sequence.reader import load_sequence_text
from pantilt.controller.sequence.timeline import plan_sequence
from pantilt.controller.settings.model import HeadConfig, JointConfig, MotionConfig

TICK_DEG = 0.088          # one servo position tick: quantisation allowed per commanded step
END_TOL_DEG = 1e-6


# ----------------------------------------------------------------------------------- strategies
@st.composite
def heads(draw):
    pan_min, pan_max = draw(st.sampled_from([(-180.0, 180.0), (-270.0, 270.0), (-170.0, 190.0)])) \
        if draw(st.booleans()) else (draw(st.floats(-270.0, -40.0)), draw(st.floats(40.0, 270.0)))
    tilt_min, tilt_max = draw(st.sampled_from([(-90.0, 90.0), (-30.0, 120.0), (-45.0, 180.0), (-90.0, 60.0)]))

    def joint(name, servo_id, lo, hi):
        return JointConfig(name, servo_id, min_deg=lo, max_deg=hi,
                           max_velocity_dps=draw(st.floats(40.0, 360.0)),
                           max_accel_dps2=draw(st.floats(150.0, 3000.0)))

    pan, tilt = joint("pan", 1, pan_min, pan_max), joint("tilt", 2, tilt_min, tilt_max)
    slowest = min(pan.max_velocity_dps, tilt.max_velocity_dps)
    motion = MotionConfig(speed_dps=min(45.0, slowest), approach_speed_dps=min(30.0, slowest))
    return HeadConfig(pan=pan, tilt=tilt, motion=motion)


def _num(x: float) -> str:
    """Fixed-point text, so the expected values are exactly what the reader sees."""
    return f"{float(x):.10f}"


def _r(x: float) -> float:
    """The value the YAML text will hold (so expected ends use exactly what the reader sees)."""
    return float(_num(x))


@st.composite
def targets(draw, head: HeadConfig, state: dict):
    """(YAML flow text, kind, payload); `state` holds the generator's idea of the current joint angles."""
    kind = draw(st.sampled_from(["joint", "joint", "relative", "zenith", "across_180", "look_at", "quat",
                                 "outside"]))
    pan, tilt = head.pan, head.tilt
    if kind == "joint":
        p, t = _r(draw(st.floats(pan.min_deg, pan.max_deg))), _r(draw(st.floats(tilt.min_deg, tilt.max_deg)))
        p, t = min(max(p, pan.min_deg), pan.max_deg), min(max(t, tilt.min_deg), tilt.max_deg)
        return f"{{pan: {_num(p)}, tilt: {_num(t)}}}", "joint", (p, t)
    if kind == "outside":  # a little beyond one limit: must be refused
        which = draw(st.sampled_from(["pan_hi", "pan_lo", "tilt_hi", "tilt_lo"]))
        over = draw(st.floats(0.01, 30.0))
        p, t = 0.0 if pan.contains(0.0) else pan.min_deg, 0.0 if tilt.contains(0.0) else tilt.min_deg
        p = pan.max_deg + over if which == "pan_hi" else pan.min_deg - over if which == "pan_lo" else p
        t = tilt.max_deg + over if which == "tilt_hi" else tilt.min_deg - over if which == "tilt_lo" else t
        return f"{{pan: {_num(p)}, tilt: {_num(t)}}}", "outside", (_r(p), _r(t))
    if kind == "relative":
        dp, dt = _r(draw(st.floats(-120.0, 120.0))), _r(draw(st.floats(-60.0, 60.0)))
        return f"{{by: {{pan: {_num(dp)}, tilt: {_num(dt)}}}}}", "relative", (dp, dt)
    if kind == "zenith":  # up on one side, then over the top (or just past it) to the other side
        up = min(draw(st.floats(60.0, 89.9)), tilt.max_deg)
        miss = draw(st.sampled_from([0.0, 0.001, 0.5, 3.0]))
        p = state["pan"] + 180.0 - miss
        if p > pan.max_deg:
            p -= 360.0
        p, up = min(max(_r(p), pan.min_deg), pan.max_deg), _r(up)
        return f"{{pan: {_num(p)}, tilt: {_num(up)}}}", "joint", (p, up)
    if kind == "across_180":  # the other side of pan = +-180 (a joint target: the long way, never wrapped)
        p = -state["pan"] if abs(state["pan"]) > 100 else draw(st.sampled_from([179.0, -179.0, 175.0]))
        p = min(max(p, pan.min_deg), pan.max_deg)
        p, t = _r(p), min(max(_r(draw(st.floats(-20.0, 40.0))), tilt.min_deg), tilt.max_deg)
        return f"{{pan: {_num(p)}, tilt: {_num(t)}}}", "joint", (p, t)
    if kind == "look_at":
        az = math.radians(draw(st.floats(-180.0, 180.0)))
        el = math.radians(draw(st.floats(-85.0, 90.0)))
        r = draw(st.floats(0.5, 20.0))
        xyz = (r * math.cos(el) * math.cos(az), r * math.cos(el) * math.sin(az), r * math.sin(el))
        return "{look_at: [" + ", ".join(_num(c) for c in xyz) + "]}", "look_at", xyz
    # a quaternion with some roll (dropped by the planner): Rz(az) * Ry(-el) * Rx(roll)
    az, el, roll = (math.radians(draw(st.floats(-180.0, 180.0))), math.radians(draw(st.floats(-80.0, 80.0))),
                    math.radians(draw(st.floats(-30.0, 30.0))))
    q = _qmul(_qmul((math.cos(az / 2), 0, 0, math.sin(az / 2)), (math.cos(-el / 2), 0, math.sin(-el / 2), 0)),
              (math.cos(roll / 2), math.sin(roll / 2), 0, 0))
    return "{quat: [" + ", ".join(_num(c) for c in q) + "]}", "look_dir", \
        (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _settings(draw, indent: str) -> list[str]:
    lines = []
    if draw(st.booleans()):
        lines.append(f"{indent}speed: {_num(draw(st.floats(20.0, 400.0)))}")
    if draw(st.booleans()):
        lines.append(f"{indent}accel: {_num(draw(st.floats(30.0, 5000.0)))}")
    return lines


@st.composite
def sequences(draw, with_inf_accel: bool):
    """(head, YAML text, expected expanded steps [(kind, payload)], start pan, start tilt, pose kinds)."""
    head = draw(heads())
    start = {"pan": _r(draw(st.floats(head.pan.min_deg, head.pan.max_deg))),
             "tilt": _r(draw(st.floats(max(head.tilt.min_deg, -60.0), min(head.tilt.max_deg, 60.0))))}
    state = dict(start)
    lines = []
    if draw(st.booleans()):
        lines.append(f"speed: {_num(draw(st.floats(20.0, 400.0)))}")
    lines.append(f"accel: {'.inf' if with_inf_accel else _num(draw(st.floats(30.0, 5000.0)))}")
    lines.append(f"rate: {_num(draw(st.sampled_from([50.0, 100.0, 200.0])))}")
    # named poses, used by later moves
    poses = {}
    if draw(st.booleans()):
        lines.append("poses:")
        for i in range(draw(st.integers(1, 3))):
            text, kind, payload = draw(targets(head, state))
            if kind == "relative":
                continue
            poses[f"pose{i}"] = (kind, payload)
            lines.append(f"  pose{i}: {text}")
    lines.append("steps:")
    expanded = []

    def step_lines(indent: str, depth: int) -> tuple[list[str], list]:
        out, flat = [], []
        for _ in range(draw(st.integers(1, 4 if depth == 0 else 2))):
            choice = draw(st.sampled_from(["move", "move", "move", "wait", "repeat"] if depth < 2 else
                                          ["move", "wait"]))
            if choice == "wait":
                w = draw(st.sampled_from([0.0, 0.05, 0.2]))
                out.append(f"{indent}- wait: {_num(w)}")
                flat.append(("wait", None))
            elif choice == "repeat":
                n = draw(st.integers(1, 3))
                inner, inner_flat = step_lines(indent + "    ", depth + 1)
                out += [f"{indent}- repeat: {n}", f"{indent}  steps:"] + inner
                flat += inner_flat * n
            else:
                if poses and draw(st.booleans()):
                    name = draw(st.sampled_from(sorted(poses)))
                    out.append(f"{indent}- move: {name}")
                    kind, payload = poses[name]
                else:
                    text, kind, payload = draw(targets(head, state))
                    out.append(f"{indent}- move: {text}")
                    if kind == "joint":
                        state["pan"], state["tilt"] = payload
                out += _settings(draw, indent + "  ")
                flat.append((kind, payload))
        return out, flat

    body, flat = step_lines("  ", 0)
    lines += body
    expanded += flat
    pose_kinds = sorted({kind for kind, _ in poses.values()})
    return head, "\n".join(lines) + "\n", expanded, start["pan"], start["tilt"], pose_kinds


# ------------------------------------------------------------------------------------- checks
def _segments(plan, across_steps: bool):
    """Index ranges checked as one stream: the whole plan, or each step from its start sample
    (the previous step's last) to its last sample."""
    n = len(plan.t_s)
    if across_steps or plan.step is None:
        return [(0, n)]
    starts = [0] + list(np.flatnonzero(np.diff(plan.step) != 0) + 1) + [n]
    return [(max(a - 1, 0), b) for a, b in zip(starts[:-1], starts[1:])]


def check_stream(head: HeadConfig, plan, *, across_steps: bool, check_accel: bool = True) -> None:
    """Positions within the limits; steps and their changes within the joint velocity/acceleration
    limits (+ one tick), each stream at rest before and after it. `check_accel=False` for
    `accel: .inf`, the seed's velocity step, which is exempt from the acceleration limit only."""
    rate = plan.rate_hz
    for joint, angle in ((head.pan, plan.pan_deg), (head.tilt, plan.tilt_deg)):
        assert np.all(np.isfinite(angle))
        assert np.all(angle >= joint.min_deg - 1e-9), (joint.name, float(angle.min()))
        assert np.all(angle <= joint.max_deg + 1e-9), (joint.name, float(angle.max()))
        for a, b in _segments(plan, across_steps):
            stream = np.concatenate([[angle[a]], angle[a:b], [angle[b - 1]]])
            step = np.abs(np.diff(stream))
            worst = int(np.argmax(step))
            assert step[worst] <= joint.max_velocity_dps / rate + TICK_DEG, \
                (joint.name, "velocity", float(step[worst] * rate), joint.max_velocity_dps, a + worst)
            if not check_accel:
                continue
            second = np.abs(np.diff(stream, 2))
            worst = int(np.argmax(second))
            assert second[worst] <= joint.max_accel_dps2 / rate ** 2 + TICK_DEG, \
                (joint.name, "acceleration", float(second[worst] * rate ** 2), joint.max_accel_dps2, a + worst)


def check_ends(timeline, expanded, start_pan, start_tilt) -> None:
    steps = timeline.steps
    assert len(steps) == len(expanded)
    pan, tilt = start_pan, start_tilt
    for step, (kind, payload) in zip(steps, expanded):
        assert step.from_pan_deg == pytest.approx(pan, abs=END_TOL_DEG)
        assert step.from_tilt_deg == pytest.approx(tilt, abs=END_TOL_DEG)
        if kind == "joint":
            pan, tilt = payload
        elif kind == "relative":
            pan, tilt = pan + payload[0], tilt + payload[1]
        elif kind in ("look_at", "look_dir"):
            p, t = math.radians(step.to_pan_deg), math.radians(step.to_tilt_deg)
            d = np.array([math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)])
            want = np.asarray(payload, dtype=float) / np.linalg.norm(payload)
            assert math.degrees(math.acos(min(1.0, float(d @ want)))) <= 1e-4, (step, payload)
            pan, tilt = step.to_pan_deg, step.to_tilt_deg
        if kind != "wait":
            assert step.to_pan_deg == pytest.approx(pan, abs=END_TOL_DEG), (step, kind, payload)
            assert step.to_tilt_deg == pytest.approx(tilt, abs=END_TOL_DEG), (step, kind, payload)
        else:
            assert (step.to_pan_deg, step.to_tilt_deg) == (step.from_pan_deg, step.from_tilt_deg)
        pan, tilt = step.to_pan_deg, step.to_tilt_deg


def plan_or_refuse(head, text, start_pan, start_tilt):
    seq = load_sequence_text(text, "gen.yaml")
    try:
        return plan_sequence(seq, head, start_pan, start_tilt)
    except (SequenceError, TargetError) as err:
        # refused: and told where (file:line:column of the step or the value)
        assert str(err).startswith("gen.yaml:"), str(err)
        return None


def expects_refusal(head, expanded, start_pan, start_tilt, pose_kinds=()) -> bool:
    """True when the generator knows the file must be refused: a target outside the limits (also in
    an unused pose), or a relative move whose end (tracked through joint targets) leaves them."""
    if "outside" in pose_kinds:
        return True
    pan, tilt, known = start_pan, start_tilt, True
    for kind, payload in expanded:
        if kind == "outside":
            return True
        if kind == "joint":
            pan, tilt, known = payload[0], payload[1], True
        elif kind == "relative" and known:
            pan, tilt = pan + payload[0], tilt + payload[1]
            if not (head.pan.contains(pan) and head.tilt.contains(tilt)):
                return True
        elif kind in ("look_at", "look_dir"):
            known = False
    return False


SETTINGS = settings(max_examples=50, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.slow   # about a second or more of emulator time or examples
@SETTINGS
@given(sequences(with_inf_accel=False))
def test_random_sequence_is_refused_or_within_every_joint_limit(case):
    head, text, expanded, start_pan, start_tilt, pose_kinds = case
    must_refuse = expects_refusal(head, expanded, start_pan, start_tilt, pose_kinds)
    timeline = plan_or_refuse(head, text, start_pan, start_tilt)
    if timeline is None:
        event("refused")
        # joint-angle targets within the limits and relative moves that stay within them are always
        # reachable (slowed where needed, never refused)
        only_joints = {kind for kind, _ in expanded} | set(pose_kinds) <= {"joint", "relative", "wait", "outside"}
        assert must_refuse or not only_joints, text
        return
    event("planned")
    assert not must_refuse, text
    check_stream(head, timeline.plan, across_steps=True)
    check_ends(timeline, expanded, start_pan, start_tilt)


def test_over_the_zenith_and_across_180_are_planned_within_limits():
    """Fixed witnesses of the two hard cases, so the property above never passes by refusing them."""
    head = HeadConfig(pan=JointConfig("pan", 1, min_deg=-180, max_deg=180),
                      tilt=JointConfig("tilt", 2, min_deg=-30, max_deg=180))
    text = ("accel: 360\nsteps:\n  - move: {pan: 0, tilt: 80}\n  - move: {pan: 180, tilt: 80}\n"
            "    speed: 90\n  - move: {pan: 170, tilt: 10}\n  - move: {pan: -170, tilt: 10}\n    speed: 170\n"
            "  - move: {look_at: [0.0, 0.0, 1.0]}\n  - repeat: 2\n    steps:\n      - move: {by: {pan: 30}}\n"
            "      - wait: 0.1\n")
    seq = load_sequence_text(text, "witness.yaml")
    timeline = plan_sequence(seq, head, 0.0, 0.0)
    check_stream(head, timeline.plan, across_steps=True)
    ends = [(s.to_pan_deg, s.to_tilt_deg) for s in timeline.steps]
    assert ends[1] == (180.0, 80.0) and ends[3] == (-170.0, 10.0)
    assert ends[4][1] == pytest.approx(90.0)                       # looked at the zenith
    assert ends[5][0] == pytest.approx(ends[4][0] + 30.0) and ends[7][0] == pytest.approx(ends[4][0] + 60.0)
    assert timeline.plan.slowed.any()                              # the zenith pass was slowed, not violated


def test_reversal_at_a_seam_within_the_joint_acceleration_limit():
    """Two moves back to back reversing pan: the seam must not add the last step of one to the first
    of the other (found by the property above: 1077 deg/s^2 against 784 before the fix)."""
    pan = JointConfig("pan", 1, min_deg=-40, max_deg=40, max_velocity_dps=40, max_accel_dps2=784)
    tilt = JointConfig("tilt", 2, min_deg=-90, max_deg=90, max_velocity_dps=40, max_accel_dps2=150)
    head = HeadConfig(pan=pan, tilt=tilt, motion=MotionConfig(speed_dps=40, approach_speed_dps=30))
    seq = load_sequence_text("accel: 1382.0\nrate: 50.0\nsteps:\n  - move: {pan: 40.0, tilt: 2.0}\n"
                             "  - move: {pan: 0.0, tilt: 0.0}\n", "seam.yaml")
    check_stream(head, plan_sequence(seq, head, 1.0, 2.0).plan, across_steps=True)


def test_exponent_numbers_are_numbers_in_sequences():
    # `1e1` is a string to YAML 1.1's resolver; users write it (the config reader accepts it too)
    seq = load_sequence_text("steps:\n  - move: {pan: 1e1, tilt: 1e-3}\n", "exp.yaml")
    assert (seq.steps[0].pose.target.pan_deg, seq.steps[0].pose.target.tilt_deg) == (10.0, 0.001)


@pytest.mark.slow   # about a second or more of emulator time or examples
@SETTINGS
@given(sequences(with_inf_accel=True))
def test_random_sequence_with_infinite_accel_keeps_position_and_velocity_limits(case):
    # `accel: .inf` asks for the seed's literal constant angular velocity: a velocity step at each
    # end of a move, so the joint acceleration limit is knowingly not applied (docs/planning.md: "accel inf").
    # Position and velocity limits still hold, near the zenith too.
    head, text, expanded, start_pan, start_tilt, pose_kinds = case
    timeline = plan_or_refuse(head, text, start_pan, start_tilt)
    if timeline is None:
        return
    assert not expects_refusal(head, expanded, start_pan, start_tilt, pose_kinds), text
    check_stream(head, timeline.plan, across_steps=False, check_accel=False)
    check_ends(timeline, expanded, start_pan, start_tilt)
