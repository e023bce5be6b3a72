"""Waiting on a real ROS graph in tests: spin an executor until something has happened."""

import time


def spin_until(executor, predicate, timeout_s: float = 10.0, step=None) -> bool:
    """Spin until predicate() is true (calling step() between spins, e.g. to publish)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if step is not None:
            step()
        executor.spin_once(timeout_sec=0.02)
        if predicate():
            return True
    return False
