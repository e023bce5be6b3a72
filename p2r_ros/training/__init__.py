"""Datasets, augmentation, the training loop, metrics (AP, MMD, TMD) and evaluation reports."""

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
    'layout_vs_truth': 'report',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
