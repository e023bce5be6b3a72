"""A real ROS graph in tests: the node under test, probe nodes, and spinning until something happened."""

import threading
import time

from rclpy.parameter import Parameter


def make_node(ros_context, executor, predictor, **params):
    """A P2RNode with the given parameter overrides, added to the executor."""
    from p2r_ros.ros.node import P2RNode

    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = P2RNode(predictor, context=ros_context, parameter_overrides=overrides)
    executor.add_node(node)
    return node


def probe(ros_context, executor, name='probe'):
    """A plain node on the executor, for a test's publishers, subscriptions and clients."""
    from rclpy.node import Node

    node = Node(name, context=ros_context)
    executor.add_node(node)
    return node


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


def play_through(executor, replayer, timeout_s: float = 60.0) -> None:
    """One pass of a Replayer's bag from its own thread while the executor spins, then a second
    more for what is still in flight.
    """
    stop = threading.Event()
    player = threading.Thread(target=replayer.play, args=(stop,))
    player.start()
    spin_until(executor, lambda: not player.is_alive(), timeout_s=timeout_s)
    spin_until(executor, lambda: False, timeout_s=1.0)
    stop.set()
    player.join()
