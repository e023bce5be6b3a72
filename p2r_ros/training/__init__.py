"""Datasets, augmentation, the training loop, metrics (AP, MMD, TMD), evaluation reports, and the
evaluation tools: calibration, the seat-rule baseline, and scoring anything with `predict`.
"""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'AugmentConfig': 'augment',
    'make_example': 'augment',
    'Dataset': 'data',
    'Sample': 'data',
    'open_dataset': 'data',
    'read_manifest': 'data',
    'detect': 'evaluation',
    'evaluation_examples': 'evaluation',
    'ground_truth': 'evaluation',
    'score': 'evaluation',
    'GroundTruth': 'metrics',
    'ScoredBoxes': 'metrics',
    'average_precision': 'metrics',
    'evaluate': 'metrics',
    'evaluate_checkpoint': 'report',
    'Reliability': 'calibration',
    'reliability': 'calibration',
    'layout_scores': 'compare',
    'sequence_layouts': 'compare',
    'SeatRule': 'seat_rule',
    'layout_vs_truth': 'report',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
