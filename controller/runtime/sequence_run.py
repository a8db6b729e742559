"""Running a sequence file on the bus: the checks made before the bus opens, and the plan builder
the session calls from the read-back start (the first pass is the approach; later passes of
`loop: forever` start where the last one's commands ended)."""
from __future__ import annotations

from ..errors import SequenceError
from ..motion.planner import Plan
from ..sequence.reader import SequenceFile, Where
from ..sequence.timeline import LoopPasses, check_forever_loop, plan_sequence, start_dependent_places
from ..settings.model import HeadConfig


def check_before_the_bus(seq: SequenceFile, head: HeadConfig) -> None:
    """Everything that does not depend on where the head is fails here, before the bus opens,
    planned from the pose within the limits nearest pan 0, tilt 0 (after `check_speed_limits`)."""
    from_pan_deg, from_tilt_deg = (min(max(0.0, joint.min_deg), joint.max_deg) for joint in head.joints)
    try:
        check_forever_loop(seq, head, plan_sequence(seq, head, from_pan_deg, from_tilt_deg))
    except SequenceError as err:
        where = Where(err.path or "", err.line or 0, err.column or 0)
        if where not in start_dependent_places(seq):
            raise
        # e.g. a first `by:` move that only fits from the real start: planned from the read-back


class SequencePlanner:
    """The session's plan builder for `seq`: call it with the start (pan_deg, tilt_deg)."""

    def __init__(self, seq: SequenceFile, head: HeadConfig):
        self.seq, self.head = seq, head
        self._checked: LoopPasses | None = None   # the later passes of `loop: forever`, checked
        self._last: Plan | None = None            # the pass being run

    def __call__(self, from_pan_deg: float, from_tilt_deg: float) -> Plan:
        seq, head = self.seq, self.head
        if self._checked is None:
            # The first pass, from the read-back start, is the approach; every pass `loop: forever`
            # reaches from there is planned and checked now, before anything moves.
            timeline = plan_sequence(seq, head, from_pan_deg, from_tilt_deg)
            self._checked = check_forever_loop(seq, head, timeline)
        else:
            # A later pass starts where the last one's commands ended, at full speed, from exactly
            # the start it was checked from, joined to the last pass as steps are joined.
            start_pan_deg, start_tilt_deg = self._checked.start_near(from_pan_deg, from_tilt_deg)
            timeline = plan_sequence(seq, head, start_pan_deg, start_tilt_deg, approach=False, after=self._last)
        self._last = timeline.plan
        return timeline.plan
