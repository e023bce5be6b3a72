"""p2r_node soak: an hour of 240 Hz poses, sampled layouts subscribed, against the node in its own process.

Measures, every interval (60 s): the node process's RSS and its CPU use over the interval (from
/proc), input messages sent and taken by the node so far (its diagnostics' `received`) and the
difference, the layouts and sampled-layout messages that arrived in the interval, and the latency
of those layouts (receipt minus the stamp of the newest pose in their window: p50 / p95 / max),
and the objects in the node's scene map (its diagnostics' `map_objects`), which every window
updates: the map's memory grows with its objects, so a looped input must leave their count flat.
The input is bench_node.py's: a generated sequence as PoseArray, sensor-data QoS, stamped with the
wall time at publish; it loops (the motion restarts, the stamps keep rising with wall time) and each
send is due at start + n / rate on the monotonic clock, so the rate does not drift over the hour.
The node runs with its defaults but for `num_samples` (`--samples`) and a 1 s diagnostics period.

At the end, a summary: RSS at the first row after warm-up (`--warmup`, default 120 s: the node's
window fills in its first 120 s and its RSS grows with it) against the last (target: within 5 %),
inputs lost over the whole run (target: 0), latency p50 / p95 / p99 over the run, layouts and
sample messages received. A missed target is reported, not an error: the exit status is 0.
Ctrl-C (or SIGTERM) ends the run early with the rows so far and the summary; the node is stopped
with SIGINT either way (killed if it does not exit within 30 s).

A row's `lost` compares the node's `received` with what had been sent by the stamp of the
diagnostics that reported it, so the second of sends since that report does not count (one or two
sent just before it may still be on their way: a row's 1 or 2 is not yet a loss); the summary's is
final, taken after the publisher stopped and the node reported once more. Layouts that arrive
after the last row are counted nowhere.

    .venv/bin/python bench/soak_node.py --minutes 60 --rate 240 --samples 10 --interval 60
    .venv/bin/python bench/soak_node.py --minutes 2 --interval 20 --warmup 40   # a quick check
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
from bench_node import motion, pose_payloads, process_sample, stamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from visualization_msgs.msg import MarkerArray

from p2r_ros.core.files import atomic_output
from p2r_ros.messages.markers import stamp_from_msg
from p2r_ros.messages.topics import DIAGNOSTICS_TOPIC, LAYOUT_TOPIC, POSES_TOPIC, SAMPLES_TOPIC
from p2r_ros.ros.process import ros_process

RSS_CHANGE_TARGET = 5.0   # per cent, first row after warm-up to the end
LATENCY_P95_TARGET = 100.0  # ms, as bench_node.py's (docs/BENCHMARKS.md); reported beside the soak's own
STOP_TIMEOUT_S = 30.0
COLUMNS = ('min', 'RSS MiB', 'CPU %', 'sent', 'received', 'lost', 'rate Hz', 'layouts', 'sample msgs',
           'map objects', 'p50 ms', 'p95 ms', 'max ms')


def node_command(args: argparse.Namespace) -> list[str]:
    """The p2r_node command line: defaults, but for the bench's parameters."""
    params = {'num_samples': args.samples, 'inference_rate_hz': args.inference_hz, 'threads': args.threads,
              'diagnostics_period_s': 1.0}
    return [str(Path(sys.executable).parent / 'p2r_node'), '--ros-args',
            *(part for name, value in params.items() for part in ('-p', f'{name}:={value}'))]


def stop_node(proc: subprocess.Popen) -> tuple[int, bool]:
    """SIGINT, then SIGKILL after STOP_TIMEOUT_S; (exit code, whether it had to be killed)."""
    if proc.poll() is not None:
        return proc.returncode, False
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=STOP_TIMEOUT_S), False
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(), True


def percentiles(values: list[float], qs: tuple[float, ...]) -> list[float | None]:
    """Rounded percentiles, or Nones when there are no values."""
    if not values:
        return [None] * len(qs)
    return [round(float(v), 1) for v in np.percentile(values, qs)]


def cell(value: object) -> str:
    """A table cell: '-' for a missing value."""
    return '-' if value is None else str(value)


def table_line(cells: list[object]) -> str:
    """One markdown table row."""
    return '| ' + ' | '.join(cell(c) for c in cells) + ' |'


class SoakClient:
    """The bench's side: one publisher of poses and the subscriptions that count what comes back."""

    def __init__(self, payloads: list[bytes], rate: float) -> None:
        self.node = Node('p2r_soak_bench')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.payloads = payloads
        self.pub = self.node.create_publisher(PoseArray, POSES_TOPIC, qos_profile_sensor_data)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(MarkerArray, LAYOUT_TOPIC, self._on_layout, reliable)
        self.node.create_subscription(MarkerArray, SAMPLES_TOPIC, self._on_samples, reliable)
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 10)
        self.sent = 0
        self.recent_stamps: deque[int] = deque(maxlen=int(10 * rate) + 1)  # wall ns, last ~10 s of sends
        self.latencies_ms: list[float] = []       # this interval's layouts
        self.all_latencies_ms: list[float] = []
        self.layouts = self.samples = 0            # this interval's messages
        self.received = 0
        self.sent_by_report = 0                    # sent up to the stamp of the last diagnostics
        self.report_stamp_ns = 0
        self.counters: dict[str, str] = {}

    def publish_next(self) -> None:
        """Send the next pose of the looped sequence, stamped now."""
        now_ns = time.time_ns()
        self.pub.publish(stamped(self.payloads[self.sent % len(self.payloads)], now_ns))
        self.recent_stamps.append(now_ns)
        self.sent += 1

    def _sent_by(self, stamp_ns: int) -> int:
        later = 0
        for s in reversed(self.recent_stamps):
            if s <= stamp_ns:
                break
            later += 1
        return self.sent - later

    def _on_layout(self, msg: MarkerArray) -> None:
        self.layouts += 1
        if msg.markers:
            self.latencies_ms.append((time.time_ns() - stamp_from_msg(msg.markers[0].header.stamp)) / 1e6)

    def _on_samples(self, msg: MarkerArray) -> None:
        self.samples += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'received' in values:
                self.report_stamp_ns = stamp_from_msg(msg.header.stamp)
                self.sent_by_report = self._sent_by(self.report_stamp_ns)
                self.received = int(values['received'])
                self.counters = values

    def take_interval(self) -> tuple[list[float], int, int]:
        """The current interval's layout latencies and message counts; the next interval starts empty."""
        out = self.latencies_ms, self.layouts, self.samples
        self.all_latencies_ms += self.latencies_ms
        self.latencies_ms, self.layouts, self.samples = [], 0, 0
        return out

    def spin_until(self, done: Callable[[], bool], stop: threading.Event, seconds: float) -> bool:
        """Spin until done() or a signal or `seconds`; whether done() came true."""
        deadline = time.monotonic() + seconds
        while not done():
            if stop.is_set() or time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def destroy(self) -> None:
        """Take the bench's node down."""
        self.executor.shutdown()
        self.node.destroy_node()


def soak(args: argparse.Namespace, client: SoakClient, proc: subprocess.Popen, stop: threading.Event,
         on_row: Callable[[dict], None]) -> tuple[list[dict], float]:
    """Publish for args.minutes, one row per interval; the rows and the seconds it ran."""
    rows: list[dict] = []
    period, seconds = 1.0 / args.rate, args.minutes * 60.0
    start = time.monotonic()
    last_t, (last_cpu, _) = start, process_sample(proc.pid)
    last_sent = 0
    next_row = start + args.interval

    def row(now: float) -> None:
        nonlocal last_t, last_cpu, last_sent
        cpu, rss = process_sample(proc.pid)
        latencies, layouts, samples = client.take_interval()
        rows.append({'minutes': round((now - start) / 60, 2), 'seconds': round(now - start, 1),
                     'rss_mib': round(rss, 1),
                     'cpu_percent': round(100 * (cpu - last_cpu) / (now - last_t), 1),
                     'sent': client.sent, 'received': client.received,
                     'lost': client.sent_by_report - client.received,
                     'rate_hz': round((client.sent - last_sent) / (now - last_t), 1),
                     'layouts': layouts, 'sample_msgs': samples,
                     'map_objects': client.counters.get('map_objects'),
                     'latency_ms': percentiles(latencies, (50, 95, 100))})
        last_t, last_cpu, last_sent = now, cpu, client.sent
        on_row(rows[-1])

    now = start
    while not stop.is_set() and (now := time.monotonic()) - start < seconds:
        if proc.poll() is not None:
            print(f'p2r_node exited with code {proc.returncode} at {(now - start) / 60:.1f} min', flush=True)
            break
        for _ in range(int((now - start) / period) + 1 - client.sent):
            client.publish_next()
        if now >= next_row:
            row(now)
            next_row += args.interval
        wake = min(start + client.sent * period, next_row)
        client.executor.spin_once(timeout_sec=max(0.0, wake - time.monotonic()))
    if proc.poll() is None and (not rows or now - start - rows[-1]['seconds'] > 1.0):
        row(now)  # the run ended between rows (Ctrl-C, or --minutes not a multiple of --interval)
    return rows, now - start


def summarise(args: argparse.Namespace, client: SoakClient, rows: list[dict], ran_s: float,
              exit_code: int, killed: bool) -> dict:
    """The run's figures and its targets."""
    after = [r for r in rows if r['seconds'] >= args.warmup - 0.5]
    base = after[0] if len(after) > 1 else None
    change = None if base is None else round(100 * (rows[-1]['rss_mib'] / base['rss_mib'] - 1), 2)
    lost = client.sent - client.received
    p50, p95, p99 = percentiles(client.all_latencies_ms, (50, 95, 99))
    return {'minutes': round(ran_s / 60, 2), 'rate_hz': args.rate, 'num_samples': args.samples,
            'rss_mib_after_warmup': None if base is None else base['rss_mib'],
            'rss_after_warmup_at_min': None if base is None else base['minutes'],
            'rss_mib_end': rows[-1]['rss_mib'] if rows else None, 'rss_change_percent': change,
            'sent': client.sent, 'received': client.received, 'lost': lost,
            'latency_ms_p50_p95_p99': [p50, p95, p99],
            'layouts': sum(r['layouts'] for r in rows), 'sample_msgs': sum(r['sample_msgs'] for r in rows),
            'targets_met': {'rss_flat': None if change is None else abs(change) <= RSS_CHANGE_TARGET,
                            'zero_lost': lost == 0,
                            'latency_p95': None if p95 is None else p95 <= LATENCY_P95_TARGET},
            'node_counters': client.counters, 'node_exit_code': exit_code, 'node_killed': killed}


def print_summary(s: dict) -> None:
    """The summary as a markdown table, then which targets were met."""
    met = s['targets_met']
    verdict = {True: 'met', False: 'MISSED', None: 'n/a'}
    print(f'\n## Summary: {s["minutes"]} min at {s["rate_hz"]:g} Hz, num_samples {s["num_samples"]}\n')
    print(table_line(['measure', 'value', 'target', 'met']))
    print(table_line(['---'] * 4))
    print(table_line([f'RSS after warm-up (at {cell(s["rss_after_warmup_at_min"])} min)',
                      f'{cell(s["rss_mib_after_warmup"])} MiB', '', '']))
    print(table_line(['RSS at the end', f'{cell(s["rss_mib_end"])} MiB', '', '']))
    print(table_line(['RSS change', f'{cell(s["rss_change_percent"])} %', f'within {RSS_CHANGE_TARGET:g} %',
                      verdict[met['rss_flat']]]))
    print(table_line(['inputs lost (sent - received)', f'{s["lost"]} of {s["sent"]}', '0',
                      verdict[met['zero_lost']]]))
    p50, p95, p99 = s['latency_ms_p50_p95_p99']
    print(table_line(['latency p50 / p95 / p99', f'{cell(p50)} / {cell(p95)} / {cell(p99)} ms',
                      f'p95 at most {LATENCY_P95_TARGET:g} ms (bench_node.py)', verdict[met['latency_p95']]]))
    print(table_line(['layouts received', s['layouts'], '', '']))
    print(table_line(['sample messages received', s['sample_msgs'], '', '']))
    counters = s['node_counters']
    keys = ('inferences', 'inference_errors', 'skipped_busy', 'input_lost', 'qos_incompatible',
            'published_layouts', 'window_frames', 'map_objects', 'map_shown')
    print('\nnode: ' + ', '.join(f'{k}={counters[k]}' for k in keys if k in counters)
          + f', exit code {s["node_exit_code"]}' + (' (killed)' if s['node_killed'] else ''))
    print('targets: ' + ', '.join(f'{name} {verdict[ok]}' for name, ok in met.items()), flush=True)


def print_row(row: dict) -> None:
    """One interval as a table line, as it comes."""
    print(table_line([row['minutes'], row['rss_mib'], row['cpu_percent'], row['sent'], row['received'],
                      row['lost'], row['rate_hz'], row['layouts'], row['sample_msgs'], row['map_objects'],
                      *row['latency_ms']]),
          flush=True)


def main() -> None:
    """Run the soak, print its rows as they come and the summary; --json writes both."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=60.0)
    parser.add_argument('--rate', type=float, default=240.0, help='poses per second')
    parser.add_argument('--samples', type=int, default=10, help="the node's num_samples")
    parser.add_argument('--interval', type=float, default=60.0, help='seconds between rows')
    parser.add_argument('--warmup', type=float, default=120.0,
                        help='seconds before the RSS baseline: the first row at or after them')
    parser.add_argument('--inference-hz', type=float, default=1.0)
    parser.add_argument('--threads', type=int, default=1, help="the node's torch threads")
    parser.add_argument('--json', type=Path, help='write the rows and the summary here')
    args = parser.parse_args()
    if args.interval <= 0 or args.minutes * 60 < args.interval:
        parser.error('--interval must be positive and at most --minutes')
    if args.json and not args.json.resolve().parent.is_dir():  # found now, not after the hour
        parser.error(f'--json {args.json}: directory {args.json.resolve().parent} does not exist')
    # Discovery on this host only; its own domain, so that a bench_node.py run beside it is not fed too.
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '78')
    payloads = pose_payloads(motion(), args.rate)
    print(f'{len(payloads)} poses ({len(payloads) / args.rate:.0f} s of motion, looped) at {args.rate:g} Hz '
          f'for {args.minutes:g} min; a row every {args.interval:g} s', flush=True)
    with ros_process() as stop:
        # Its own session: a Ctrl-C at the terminal reaches the bench only, which then stops the node.
        proc = subprocess.Popen(node_command(args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        client = SoakClient(payloads, args.rate)
        try:
            matched = client.spin_until(lambda: client.pub.get_subscription_count() > 0
                                        and client.node.count_publishers(SAMPLES_TOPIC) > 0
                                        and client.node.count_publishers(LAYOUT_TOPIC) > 0, stop, 90.0)
            if not matched:
                print('p2r_node did not come up (or the bench was stopped)', file=sys.stderr)
                return
            client.spin_until(lambda: False, stop, 2.0)  # discovery completes on both sides
            print('\n' + table_line(list(COLUMNS)) + '\n' + table_line(['---'] * len(COLUMNS)), flush=True)
            rows, ran_s = soak(args, client, proc, stop, print_row)
            last_send_ns = client.recent_stamps[-1] if client.recent_stamps else 0
            # The node's count after the last pose: a report stamped a second after it.
            client.spin_until(lambda: client.report_stamp_ns > last_send_ns + 1_000_000_000,
                              threading.Event(), 10.0)
        finally:
            exit_code, killed = stop_node(proc)
            client.destroy()
    summary = summarise(args, client, rows, ran_s, exit_code, killed)
    print_summary(summary)
    if args.json:
        with atomic_output(args.json) as tmp:
            tmp.write_text(json.dumps({'args': {k: str(v) if isinstance(v, Path) else v
                                                for k, v in vars(args).items()},
                                       'rows': rows, 'summary': summary}, indent=1) + '\n')


if __name__ == '__main__':
    main()
