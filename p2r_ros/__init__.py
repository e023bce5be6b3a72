"""p2r_ros: P2R-Net (Pose2Room) for ROS 2, furniture layouts from human pose streams.

`from p2r_ros import Predictor, Trajectory` is the public API (ARCHITECTURE §4.1). They load on
first use, so that tools which never run the model (the generator, bag tools) do not import torch.
"""

__version__ = '0.1.0'
__all__ = ['Layout', 'Prediction', 'Predictor', 'Trajectory']

_LAZY = {'Predictor': 'p2r_ros.predictor', 'Trajectory': 'p2r_ros.trajectory',
         'Layout': 'p2r_ros.layout', 'Prediction': 'p2r_ros.layout'}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
