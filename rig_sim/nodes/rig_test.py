"""The test a rig node is running: its commands, posts, pacing state and what its consumers reported."""

from __future__ import annotations

from dataclasses import dataclass, field

from rig_interfaces.msg import RigStatus
from rig_sim.rig.description import RigParameters, TestSpec

STATE_NAMES = {RigStatus.IDLE: "idle", RigStatus.SETTLING: "settling", RigStatus.RUNNING: "running",
               RigStatus.FINISHED: "finished", RigStatus.FAULT: "fault"}


@dataclass
class RunningTest:
    """The test the rig is running: its commands, posts, pacing and what the consumers reported."""

    spec: TestSpec
    rig: RigParameters
    track: object  # rig_sim.rig.profiles.CommandTrack
    bank: object  # rig_sim.rig.actuator.ActuatorBank
    start_ns: int  # stamp of sample 0 [ns]
    block: int  # samples per message [-]
    rtf: float  # real-time factor [-], 0 = as fast as the consumers allow
    wall0: float  # monotonic time of the start [s]
    consumers: list[str]
    window: int  # blocks a consumer may lag [-]
    next: int = 0  # index of the next sample to publish [-]
    finish_reason: str = ""
    progress: dict[str, int] = field(default_factory=dict)  # consumer -> next index it expects [-]
    written: dict[str, int] = field(default_factory=dict)  # consumer -> next index it holds durably [-]
    progress_time: dict[str, float] = field(default_factory=dict)  # consumer -> monotonic time of its last report
    in_graph: set[str] = field(default_factory=set)  # consumers seen subscribed during this test
    lost: dict[str, str] = field(default_factory=dict)  # consumer -> why it is considered lost
    peak_disp: float = 0.0  # largest |measured post displacement| so far [m]
    peak_vel: float = 0.0  # [m/s]
    peak_acc: float = 0.0  # [m/s^2]
    decile: int = 0  # last 10 % step logged
    delivered: bool = False  # every reader of /rig/test has the description (or the wait for it is over)

    @property
    def n(self) -> int:
        """Samples of the (possibly ramped-down) command track."""
        return self.track.n

    @property
    def elapsed(self) -> float:
        """Test time published so far [s]."""
        return self.next * self.spec.sample_period

    def margins(self) -> tuple[float, float, float]:
        """Stroke [m], velocity [m/s], acceleration [m/s^2] limit minus the peak so far."""
        return (self.rig.stroke_limit - self.peak_disp, self.rig.velocity_limit - self.peak_vel,
                self.rig.acceleration_limit - self.peak_acc)

    def held(self, consumer: str) -> int:
        """Next sample index ``consumer`` holds durably (the recorder: in its bag), as it reported it [-]."""
        return min(self.written.get(consumer, 0), self.progress.get(consumer, 0))

    def unwritten(self, consumer: str) -> str:
        """What ``consumer`` received but had not yet written (the recorder's chunk in progress), or ""."""
        more = self.progress.get(consumer, 0) - self.held(consumer)
        return f" ({more} more received, not written)" if more > 0 else ""

    def gating(self) -> list[str]:
        """Consumers whose progress gates the as-fast-as-possible mode (lost ones no longer do)."""
        return [c for c in self.consumers if c not in self.lost]
