"""Running trained weights: checkpoints in, windows preprocessed, Layouts out (`Predictor`)."""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'CheckpointError': 'errors',
    'InputError': 'errors',
    'WindowError': 'errors',
    'load_checkpoint': 'checkpoint',
    'save_checkpoint': 'checkpoint',
    'load_trajectory': 'inputs',
    'Predictor': 'predictor',
    'model_input': 'preprocess',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
