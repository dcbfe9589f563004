"""The rig node's pacing: when each block of post motion is released, and the block itself.

Real time (``real_time_factor`` > 0): a block is released once its last sample is due at that rate, paced from the
stamp of sample 0. As fast as possible (0): a block leaves only when every gating consumer has reported on
``/rig/progress`` that it has processed all but ``window_blocks`` blocks (back-pressure, no loss). Sample 0 waits
until every reader of ``/rig/test`` has acknowledged the description (bounded). :class:`RigPacing` is mixed into
:class:`rig_sim.nodes.rig_node.RigNode` (it uses the node's publishers, ``_test``, ``_end`` and ``_set_state``).
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from rig_interfaces.msg import ActuatorState, RigStatus
from rig_sim import streams, topics
from rig_sim.nodes.convert import to_ros
from rig_sim.nodes.rig_test import RunningTest
from rig_sim.rig.profiles import ramp_down

#: sample 0 waits at most this long [s] for every reader of /rig/test to acknowledge the description (a live reader
#: acknowledges it long before sample 0 is due: the bound only matters for a reader that died while still matched)
DESCRIPTION_ACK_WAIT = 2.0


class RigPacing:
    """Block release and publication of the rig node (a mixin of :class:`rig_sim.nodes.rig_node.RigNode`)."""

    def _tick(self) -> None:
        test = self._test
        if test is None or not self._running():
            return
        if not test.delivered:
            test.delivered = self._description_delivered(test)
            if not test.delivered:
                return
        if test.rtf > 0:
            # a block is released once its last sample is due at the real-time factor
            due = min(int((time.monotonic() - test.wall0) * test.rtf / test.spec.sample_period) + 1, test.n)
            while self._running() and (test.next + test.block <= due or (due == test.n > test.next)):
                self._publish_block()
            self._pace(test)
        else:
            for _ in range(8):  # a few blocks per tick, each gated by the consumers' progress
                if not self._running() or not self._consumers_ready():
                    break
                self._publish_block()

    def _description_delivered(self, test: RunningTest) -> bool:
        """Sample 0 leaves only once every matched reader of /rig/test has acknowledged the description (so a
        consumer knows the test before its first block) -- or ``DESCRIPTION_ACK_WAIT`` after the start, logged."""
        # a poll: 1 ns, as a zero timeout means 'unspecified' to rmw, i.e. wait forever
        if self._pub_test.wait_for_all_acked(Duration(nanoseconds=1)):
            return True
        waited = time.monotonic() - test.wall0
        if waited < DESCRIPTION_ACK_WAIT:
            return False
        self.get_logger().warning(f"test {test.spec.test_id}: the description was not acknowledged by every reader "
                                  f"of {topics.TEST} within {waited:.1f} s; releasing sample 0 anyway")
        return True

    def _pace(self, test: RunningTest) -> None:
        """Real time: a last block shorter than the others is due before the next block tick; tick then."""
        left = test.n - test.next
        if 0 < left < test.block and self._timer is not None:
            due = test.wall0 + (test.n - 1) * test.spec.sample_period / test.rtf
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(max(due - time.monotonic(), 0.001), self._tick)

    def _consumers_ready(self) -> bool:
        test = self._test
        lag = test.window * test.block
        return all(test.progress.get(c, 0) >= test.next - lag for c in test.gating())

    def _publish_block(self) -> int:
        """Run the posts through the next block of commands and publish it; return its sample count."""
        test = self._test
        t_begin = time.time_ns()
        spec, track, i0 = test.spec, test.track, test.next
        i1 = min(i0 + test.block, track.n)
        blk = test.bank.step_block(track.displacement[:, i0:i1], track.velocity[:, i0:i1],
                                   track.acceleration[:, i0:i1])
        t_stepped = time.time_ns()
        msg = to_ros(ActuatorState(), streams.actuator_state_dict(blk, test.start_ns))
        t_built = time.time_ns()
        self._pub_state.publish(msg)
        t_published = time.time_ns()
        due = test.start_ns + int((i1 - 1) * spec.sample_period / test.rtf * 1e9) if test.rtf > 0 else t_begin
        self._times.record(i0, (due, t_begin, t_stepped, t_built, t_published))
        test.next = i0 + blk.count
        if blk.count:
            test.peak_disp = max(test.peak_disp, float(np.max(np.abs(blk.displacement))))
            test.peak_vel = max(test.peak_vel, float(np.max(np.abs(blk.velocity))))
            test.peak_acc = max(test.peak_acc, float(np.max(np.abs(blk.acceleration))))
        last_ns = streams.sample_stamp_ns(test.start_ns, test.next - 1, spec.sample_period)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(last_ns, 1_000_000_000)
        self._pub_clock.publish(clock)
        if blk.fault is not None:
            f = blk.fault
            self._fault = (f.post.lower(), f.limit)
            self._end(RigStatus.FAULT, f"limit breach, test aborted: {f.reason}")
        elif test.next >= track.n:
            reason = test.finish_reason or f"test {spec.test_id} completed"
            if test.lost:
                reason += "; consumers lost: " + "; ".join(test.lost.values())
            self._end(RigStatus.FINISHED, reason)
        else:
            if self._state == RigStatus.SETTLING and test.elapsed >= spec.start_delay:
                self._set_state(RigStatus.RUNNING, f"test {spec.test_id} running")
            self._log_decile()
        return blk.count

    def _log_decile(self) -> None:
        test = self._test
        decile = int(10 * test.next / max(test.n, 1))
        if decile > test.decile and not test.finish_reason:  # a stop's ramp is no share of the planned test
            test.decile = decile
            s, v, a = test.margins()
            self.get_logger().info(
                f"test {test.spec.test_id}: {10 * decile} % ({test.elapsed:.1f} of {test.spec.duration:g} s); "
                f"margins: stroke {s * 1e3:.1f} mm, velocity {v:.3f} m/s, acceleration {a:.1f} m/s^2")

    def ramp_down(self, reason: str) -> None:
        """Replace the rest of the command track by a ramp of every post to 0 (``profiles.ramp_down``)."""
        test = self._test
        test.track = ramp_down(test.track, test.next, test.rig, test.spec.sample_period)
        test.finish_reason = f"stopped: {reason}"
        self.get_logger().info(f"test {test.spec.test_id}: stop requested ({reason}): ramping the posts to 0 "
                               f"over {(test.n - test.next) * test.spec.sample_period:.2f} s")
