"""P2R-Net speed and memory per preset: parameters, inference latency, training throughput.

    .venv/bin/python bench/bench_model.py --preset small
    .venv/bin/python bench/bench_model.py --preset paper --steps 3

Latency is the median of --repeats runs at batch 1 on a 2-minute window (600 frames at 5 fps,
resampled to the preset's T), with 1 and 2 torch threads: the maximum-likelihood layout (encode,
decode, NMS, boxes back in the input frame) and 10 sampled layouts from the same encoder pass.
Training throughput is sequences per second of forward + backward + Adam steps at the preset's
batch size on generated-like input. Targets for `small`: ML <= 25 ms on one core, 10
samples <= twice that.
"""

import argparse
import resource
import statistics
import time

import numpy as np
import torch

from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.model import LossConfig, P2RNet, P2RNetConfig, TrainConfig, compute_loss, count_parameters


def walking_window(seconds: float = 120.0, fps: float = 5.0) -> Trajectory:
    """A person walking a loop through a room with stops: realistic extent, 600 frames."""
    rng = np.random.default_rng(0)
    t = np.arange(int(seconds * fps)) / fps
    pelvis = np.column_stack([2.0 * np.cos(t / 10), 1.5 * np.sin(t / 7), 0.9 + 0.02 * np.sin(6 * t)])
    joints = pelvis[:, None] + rng.normal(0, 0.25, (len(t), 22, 3)) * np.array([0.5, 0.5, 1.0])
    return Trajectory.from_array(joints, fps=fps)


def median_ms(fn: object, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(1000 * (time.perf_counter() - start))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--preset', default='small')
    parser.add_argument('--repeats', type=int, default=20)
    parser.add_argument('--steps', type=int, default=10, help='training steps to time')
    parser.add_argument('--checkpoint', help='time these weights (default: random ones)')
    args = parser.parse_args()
    predictor = (Predictor.load(args.checkpoint) if args.checkpoint
                 else Predictor.untrained(args.preset))
    window = walking_window()
    print(f'preset {args.preset}: {count_parameters(predictor.model):,} parameters, '
          f'T = {predictor.num_frames}')
    for threads in (1, 2):
        torch.set_num_threads(threads)
        ml = median_ms(lambda: predictor.predict(window), args.repeats)
        both = median_ms(lambda: predictor.predict_with_samples(window, n=10), args.repeats)
        print(f'{threads} thread(s): ML layout {ml:.1f} ms, ML + 10 sampled layouts {both:.1f} ms '
              f'(median of {args.repeats})')
    torch.set_num_threads(2)
    config = P2RNetConfig.from_preset(args.preset)
    batch = TrainConfig.from_preset(args.preset).batch_size
    model, loss_config = P2RNet(config).train(), LossConfig.from_preset(args.preset)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    joints = torch.from_numpy(np.stack([
        np.interp(np.linspace(0, 599, config.num_frames), np.arange(600),
                  window.joints.reshape(600, -1)[:, k]) for k in range(66)], -1)
        .reshape(config.num_frames, 22, 3)).float()[None].repeat(batch, 1, 1, 1)
    boxes = torch.zeros(batch, 10, 7)
    boxes[:, :4, :3] = torch.tensor([[2.0, 0.0, 0.4], [0.0, 1.5, 0.4], [-2.0, 0.0, 0.9],
                                     [0.0, -1.5, 0.5]])
    boxes[:, :, 3:6] = 0.8
    labels = torch.zeros(batch, 10, dtype=torch.long)
    box_mask = torch.zeros(batch, 10, dtype=torch.bool)
    box_mask[:, :4] = True

    def step() -> None:
        enc, out = model(joints, None)
        loss = compute_loss(enc, out, boxes, labels, box_mask, loss_config)['total']
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step_ms = median_ms(step, args.steps)
    print(f'training (2 threads, batch {batch}): {step_ms:.0f} ms per step, '
          f'{1000 * batch / step_ms:.1f} sequences/s')
    print(f'peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB')


if __name__ == '__main__':
    main()
