"""ROS domain claims: every DDS test (and the shared live recording) holds a ROS_DOMAIN_ID no other holds."""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

# Concurrent DDS tests must never hear each other (ROS_ENV.md, item 8): each test that asks for `ros_domain`
# gets a ROS_DOMAIN_ID (1..100) that no other test -- of this pytest run or of any other on this machine -- holds
# at the same time: a domain is claimed by an exclusive flock on DOMAIN_LOCKS/<id>.lock, held for the test and
# released by the kernel when the holder ends, even killed (no stale claims).
DOMAIN_LOCKS = Path(os.environ.get("RIG_SIM_DOMAIN_LOCKS", "/tmp/rig_sim_ros_domains"))
DOMAINS = range(1, 101)
_next = [os.getpid() % len(DOMAINS)]  # where this run starts looking: concurrent runs rarely even try the same one


def claim_domain(timeout_s: float = 600.0) -> tuple[int, int]:
    """(domain id, fd of its held lock file): the first free id from this run's position on; waits while all are
    held (at most ``timeout_s`` [s])."""
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    deadline = time.monotonic() + timeout_s
    while True:
        for k in range(len(DOMAINS)):
            domain = DOMAINS[(_next[0] + k) % len(DOMAINS)]
            fd = os.open(DOMAIN_LOCKS / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            _next[0] = (_next[0] + k + 1) % len(DOMAINS)  # the next test takes the next id (nothing lingers on it)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return domain, fd
        if time.monotonic() > deadline:
            raise RuntimeError(f"no free ROS domain in {DOMAINS} for {timeout_s} s (locks in {DOMAIN_LOCKS})")
        time.sleep(0.2)
