"""`p2r evaluate`: a checkpoint's scores on a split's test part, as JSON and markdown tables."""

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from p2r_ros.core.files import atomic_output, check_outputs
from p2r_ros.core.geometry import box_iou
from p2r_ros.core.layout import Layout
from p2r_ros.inference.checkpoint import checkpoint_paths
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS, Predictor
from p2r_ros.training.data import open_dataset
from p2r_ros.training.evaluation import detect, evaluation_examples, ground_truth, score

# The paper's Table 1 (VirtualHome), for the markdown beside ours.
PAPER_MAP_AT_05 = {'s1': 42.2, 's2': 35.3}
INTERVAL_LEVEL = 0.9  # of the mAP's bootstrap interval over the test sequences


def markdown_tables(report: dict, split: str) -> str:
    """Per-class AP@0.5 and the headline numbers, in percent like the paper."""
    classes = report['classes']
    lines = ['| ' + ' | '.join(['metric', *classes]) + ' |', '|' + '---|' * (len(classes) + 1),
             '| AP@0.5 | ' + ' | '.join(f'{100 * report["ap@0.5"][c]:.1f}' for c in classes) + ' |',
             '| AP@0.25 | ' + ' | '.join(f'{100 * report["ap@0.25"][c]:.1f}' for c in classes)
             + ' |', '',
             '| | ours | paper |', '|---|---|---|',
             f'| mAP@0.5 (ML layout) | {100 * report["map@0.5"]:.1f} | {PAPER_MAP_AT_05[split]} |',
             f'| mAP@0.25 (ML layout) | {100 * report["map@0.25"]:.1f} | |']
    if 'map@0.5_interval' in report:
        lines += [f'| mAP@{t} (ML layout), {100 * INTERVAL_LEVEL:g} % interval over test sets '
                  f'drawn by room from these {report["sequences"]} sequences | '
                  + '-'.join(f'{100 * v:.1f}' for v in report[f'map@{t}_interval']) + ' | |'
                  for t in ('0.5', '0.25')]
    if 'tmd' in report:
        lines += [f'| MMD@0.5 (best whole run of {report["hypotheses"]}) | '
                  f'{100 * report["mmd@0.5"]:.1f} | |',
                  f'| MMD@0.5 (per-sequence best of {report["hypotheses"]}) | '
                  f'{100 * report["mmd_best_of_n@0.5"]:.1f} | |',
                  '| TMD | ' + ('undefined: no box published' if report['tmd'] is None
                               else f'{report["tmd"]:.2f}') + ' | |']
    return '\n'.join(lines) + '\n'


def layout_vs_truth(layout: Layout, boxes: np.ndarray, labels: Sequence[str], iou: float = 0.25) -> str:
    """A markdown table of every reference object and the predicted box that overlaps it most.

    A reference object counts as found when that box has its class and a 3D IoU of at least
    `iou`; predicted boxes found for no object are listed as extra.
    """
    rows, _, _ = layout.arrays()
    overlap = box_iou(np.asarray(boxes).reshape(-1, 7), rows) if len(rows) and len(boxes) else \
        np.zeros((len(boxes), len(rows)))
    lines = ['| object | best predicted box | 3D IoU | found |', '|---|---|---|---|']
    used = set()
    for i, label in enumerate(labels):
        j = int(overlap[i].argmax()) if len(rows) else -1
        if j < 0 or overlap[i, j] == 0:
            lines.append(f'| {label} | - | 0.00 | no |')
            continue
        box = layout.boxes[j]
        found = box.label == label and overlap[i, j] >= iou
        used.update([j] if found else [])
        lines.append(f'| {label} | {box.label} {box.score:.2f} | {overlap[i, j]:.2f} | '
                     f'{"yes" if found else "no"} |')
    extra = [f'{b.label} {b.score:.2f}' for j, b in enumerate(layout.boxes) if j not in used]
    found_count = sum(line.endswith('| yes |') for line in lines)
    lines += ['', f'{found_count} of {len(labels)} objects found (same class, 3D IoU >= {iou:g}); '
              f'{len(extra)} other predicted boxes' + (f': {", ".join(extra)}' if extra else '')]
    return '\n'.join(lines) + '\n'


def evaluate_checkpoint(checkpoint: str | Path | None, data: str | Path, split: str,
                        out: str | Path | None = None, hypotheses: int = 10, seed: int = 0,
                        limit: int | None = None, progress: bool = True) -> dict:
    """Score a checkpoint on `split`/test; write OUT.json and OUT.md when out is given (refused
    before any work if they would overwrite the checkpoint or the data).
    """
    if split not in PAPER_MAP_AT_05:
        raise ValueError(f'split must be s1 or s2, got {split!r}')
    if out is not None:
        check_outputs([*checkpoint_paths(checkpoint or DEFAULT_WEIGHTS), data],
                      dict(zip(('--out (.json)', '--out (.md)'), report_paths(out), strict=True)))
    predictor = Predictor.load(checkpoint)
    samples = list(open_dataset(data, f'{split}/test'))[:limit]
    if not samples:
        raise ValueError(f'{data}: split {split} has no test sequences')
    examples = evaluation_examples(samples, predictor.num_frames)
    ml, sampled_eval, sampled_pub = detect(predictor.network, examples, predictor.decode_config,
                                           predictor.class_sizes, hypotheses=hypotheses, seed=seed,
                                           progress=progress)
    report = score(ml, ground_truth(examples), sampled_eval, sampled_pub,
                   rooms=[s.room_id for s in samples], seed=seed, level=INTERVAL_LEVEL)
    report.update({'split': split, 'sequences': len(samples), 'hypotheses': hypotheses,
                   'checkpoint': str(checkpoint or 'shipped')})
    report['markdown'] = markdown_tables(report, split)
    if out is not None:
        json_path, markdown_path = report_paths(out)
        with atomic_output(json_path) as tmp:
            tmp.write_text(json.dumps({k: v for k, v in report.items() if k != 'markdown'},
                                      indent=1) + '\n')
        with atomic_output(markdown_path) as tmp:
            tmp.write_text(report['markdown'])
    return report


def report_paths(out: str | Path) -> tuple[Path, Path]:
    """(OUT.json, OUT.md) of an output stem: a stem with dots in it (eval.v2) keeps them, and a
    stem given with .json or .md loses that suffix.
    """
    stem = Path(out)
    if stem.suffix in ('.json', '.md'):
        stem = stem.with_suffix('')
    return stem.with_name(stem.name + '.json'), stem.with_name(stem.name + '.md')
