"""p2r_replay: a rosbag2 recording back onto ROS topics, with /clock, for nodes on use_sim_time.

PyPI ROS has no `ros2 bag play`, so this is ours: messages go out in log-time order, as the bytes
that were recorded (no decode and re-encode), paced by their log times at `--rate`, and /clock
follows the bag's time so timers and stamps in the receiving nodes run on recording time. A looped
bag sends /clock backwards at each restart, which is how p2r_node knows to clear its window.

    p2r_replay BAG [--rate R] [--loop] [--topics T ...] [--wait-for-subscribers S]
"""

import argparse
import sys
import threading
import time
from collections.abc import Sequence

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from p2r_ros.bags.bag import bag_topics, message_class, read_messages
from p2r_ros.bags.errors import BagError
from p2r_ros.core.entry import run_program
from p2r_ros.ros.process import ros_process

CLOCK_TOPIC = '/clock'
# Between messages /clock still advances at this rate, so timers in sim time fire on schedule even
# across pauses in the recording.
CLOCK_RATE_HZ = 100.0
REPLAY_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Replayer(Node):
    """Publishers for a bag's topics and /clock; `play` sends one pass of the bag."""

    def __init__(self, bag: str, topics: Sequence[str] | None, rate: float, clock: bool = True,
                 **node_kwargs: object) -> None:
        super().__init__('p2r_replay', **node_kwargs)
        available = bag_topics(bag)
        wanted = list(available) if not topics else list(topics)
        absent = [t for t in wanted if t not in available]
        if absent:
            raise BagError(f'{bag} has no topic {", ".join(absent)} (topics there: {", ".join(available)})')
        if not rate > 0:
            raise BagError(f'--rate must be > 0, got {rate}')
        self.bag, self.topics, self.rate = bag, wanted, rate
        self.publishers_by_topic = {t: self.create_publisher(message_class(available[t]), t, REPLAY_QOS)
                                    for t in wanted}
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10) if clock else None
        self.sent = 0

    def wait_for_subscribers(self, timeout_s: float, stop: threading.Event) -> bool:
        """Wait until every replayed topic has a subscriber (or the timeout or a signal)."""
        end = time.monotonic() + timeout_s
        while not stop.is_set() and time.monotonic() < end:
            if all(p.get_subscription_count() > 0 for p in self.publishers_by_topic.values()):
                return True
            stop.wait(0.05)
        return False

    def _publish_clock(self, bag_ns: int) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=Time(nanoseconds=bag_ns).to_msg()))

    def play(self, stop: threading.Event) -> bool:
        """One pass over the bag, paced by log time; False if a signal cut it short."""
        started_wall, first_ns, clock_ns = time.monotonic(), None, None
        clock_step_ns = int(1e9 / CLOCK_RATE_HZ * self.rate)
        for message in read_messages(self.bag, self.topics):
            if first_ns is None:
                first_ns = clock_ns = message.log_time_ns
            # Sleep until the message is due, advancing /clock on the way.
            while True:
                due = started_wall + (message.log_time_ns - first_ns) / 1e9 / self.rate
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                if stop.wait(min(wait, 1.0 / CLOCK_RATE_HZ)):
                    return False
                clock_ns = min(clock_ns + clock_step_ns, message.log_time_ns)
                self._publish_clock(clock_ns)
            if stop.is_set():
                return False
            # The message goes out before the clock reaches its time, so a timer due at exactly that
            # time already has it (what offline processing assumes).
            self.publishers_by_topic[message.topic].publish(message.raw)
            clock_ns = message.log_time_ns
            self._publish_clock(clock_ns)
            self.sent += 1
        return True


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; exit code 0 when the bag was played (or a signal stopped it)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='p2r_replay', description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='rosbag2 directory, .mcap or .db3')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed factor (default 1)')
    parser.add_argument('--loop', action='store_true', help='play the bag again and again')
    parser.add_argument('--topics', nargs='+', help='replay only these topics (default all)')
    parser.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds until every replayed topic has a subscriber')
    args = parser.parse_args(own)
    with ros_process(['p2r_replay', *ros_args]) as stop:
        node = Replayer(args.bag, args.topics, args.rate, clock=not args.no_clock)
        if args.wait_for_subscribers > 0 and not node.wait_for_subscribers(args.wait_for_subscribers,
                                                                           stop):
            node.get_logger().warn('not every topic has a subscriber; playing anyway')
        while node.play(stop) and args.loop:
            pass
        node.get_logger().info(f'replayed {node.sent} messages from {args.bag}')
        node.destroy_node()
    return 0


if __name__ == '__main__':
    sys.exit(run_program(main))
