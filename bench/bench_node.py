"""p2r_node under load: a 60/120/240 Hz pose publisher against the node in its own process.

Measures, per rate: input messages the node did not take (sent - received, from its diagnostics),
latency from the newest pose's stamp (wall time at publish) to receipt of the layout stamped with it,
the node's own inference time (wall clock and its worker thread's CPU time, from its diagnostics),
and the node process's CPU use and RSS over time.

    .venv/bin/python bench/bench_node.py --rates 60 120 240 --seconds 60
"""

import argparse
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from visualization_msgs.msg import MarkerArray

from p2r_ros.bags.recording import resample_to_rate
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import stamp_from_msg
from p2r_ros.messages.poses import pose_array
from p2r_ros.messages.topics import DIAGNOSTICS_TOPIC, LAYOUT_TOPIC, POSES_TOPIC
from p2r_ros.synth.dataset import default_options, generate_dataset
from p2r_ros.training.data import open_dataset

ROOT = Path(__file__).resolve().parents[1]
TICKS = os.sysconf('SC_CLK_TCK')
SAMPLE_PERIOD_S = 5.0  # CPU and RSS of the node; the first period is its warm-up and is not reported


def process_sample(pid: int) -> tuple[float, float]:
    """(CPU seconds so far, RSS MiB) of a process and any children it started, from /proc."""
    cpu = rss = 0.0
    for each in [pid, *map(int, Path(f'/proc/{pid}/task/{pid}/children').read_text().split())]:
        fields = Path(f'/proc/{each}/stat').read_text().rsplit(')', 1)[1].split()
        cpu += (int(fields[11]) + int(fields[12])) / TICKS
        rss += next(int(line.split()[1]) for line in Path(f'/proc/{each}/status').read_text().splitlines()
                    if line.startswith('VmRSS')) / 1024
    return cpu, rss


def stamped(payload: bytes, stamp_ns: int) -> bytes:
    """A serialised PoseArray with its header stamp set (CDR little-endian: the stamp's sec and
    nanosec follow the 4-byte encapsulation header).
    """
    return payload[:4] + struct.pack('<iI', *divmod(stamp_ns, 1_000_000_000)) + payload[12:]


def motion(seed: int = 5) -> np.ndarray:
    """A generated sequence's joints at 30 fps, to loop over (profile 1: busy with interactions)."""
    out = Path('/tmp') / f'p2r_bench_node_{seed}'
    if not (out / 'manifest.json').exists():
        generate_dataset(out, default_options(1, rooms=1, seed=seed, fps=30.0, behaviour_version=1),
                         workers=1, progress=False, force=True)
    sample = open_dataset(out)[0]
    return sample.joints


def pose_payloads(joints: np.ndarray, rate: float) -> list[bytes]:
    """The 30 fps sequence at `rate` as serialised PoseArrays, to be stamped at publish (stamped).

    Serialised once: the publisher shares the node's two cores, and building 22 Pose objects per
    message would cost it more CPU than the node spends taking them.
    """
    up = resample_to_rate(Trajectory.from_array(joints, fps=30.0), rate).joints
    return [serialize_message(pose_array(frame, 0, 'world')) for frame in up]


def run_rate(rate: float, seconds: float, joints: np.ndarray, inference_hz: float,
             threads: int) -> dict:
    """One node process fed at `rate` for `seconds`."""
    payloads = pose_payloads(joints, rate)
    node_proc = subprocess.Popen(
        [str(Path(sys.executable).parent / 'p2r_node'), '--ros-args', '-p',
         f'inference_rate_hz:={inference_hz}', '-p', 'diagnostics_period_s:=1.0',
         '-p', f'threads:={threads}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('bench_publisher', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    pub = node.create_publisher(PoseArray, POSES_TOPIC, qos_profile_sensor_data)
    latencies: list[float] = []
    inference_ms: list[float] = []
    inference_cpu_ms: list[float] = []
    received = {'count': 0}

    def on_layout(msg: MarkerArray) -> None:
        if msg.markers:
            latencies.append((time.time_ns() - stamp_from_msg(msg.markers[0].header.stamp)) / 1e6)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'received' in values:
                received['count'] = int(values['received'])
            if values.get('inference_latency_ms'):
                inference_ms.append(float(values['inference_latency_ms']))
                inference_cpu_ms.append(float(values['inference_cpu_ms']))

    node.create_subscription(MarkerArray, LAYOUT_TOPIC, on_layout,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diagnostics, 10)
    try:
        deadline = time.monotonic() + 90
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 2.0  # discovery completes on both sides before the first pose
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        period, sent, samples = 1.0 / rate, 0, []
        start = time.monotonic()
        next_sample = start
        while (now := time.monotonic()) - start < seconds:
            due = int((now - start) / period) + 1
            while sent < due:
                pub.publish(stamped(payloads[sent % len(payloads)], time.time_ns()))
                sent += 1
            if now >= next_sample:
                samples.append((now - start, *process_sample(node_proc.pid)))
                next_sample += SAMPLE_PERIOD_S
            executor.spin_once(timeout_sec=max(0.0, start + sent * period - time.monotonic()))
        end = time.monotonic() + 3.0
        while time.monotonic() < end:  # the last diagnostics
            executor.spin_once(timeout_sec=0.05)
    finally:
        node_proc.send_signal(2)
        code = node_proc.wait(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    t, cpu, rss = np.array(samples).T
    busy = np.diff(cpu) / np.diff(t)
    lat = np.array(latencies) if latencies else np.array([np.nan])
    return {'rate_hz': rate, 'sent': sent, 'received': received['count'],
            'dropped': sent - received['count'], 'layouts': len(latencies),
            'latency_ms': np.percentile(lat, [50, 95, 99]).round(1).tolist(),
            **{f'{name}_median_max': [round(float(np.median(values)), 1), round(float(np.max(values)), 1)]
               if values else None
               for name, values in (('inference_ms', inference_ms), ('inference_cpu_ms', inference_cpu_ms))},
            'cpu_percent_first_last': [round(100 * float(busy[1]), 1), round(100 * float(busy[-1]), 1)],
            'rss_mib': [round(float(r), 1) for r in rss[1::max(1, len(rss) // 6)]],
            'exit_code': code}


def main() -> None:
    """Run every rate and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[60.0, 120.0, 240.0])
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--inference-hz', type=float, default=1.0)
    parser.add_argument('--threads', type=int, default=1, help="the node's torch threads")
    args = parser.parse_args()
    if args.seconds < 3 * SAMPLE_PERIOD_S:
        parser.error(f'--seconds must be at least {3 * SAMPLE_PERIOD_S:g}: CPU use is reported from the '
                     f'second {SAMPLE_PERIOD_S:g} s on')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '77')
    joints = motion()
    for rate in args.rates:
        result = run_rate(rate, args.seconds, joints, args.inference_hz, args.threads)
        print(' '.join(f'{k}={v}' for k, v in result.items()), flush=True)


if __name__ == '__main__':
    main()
