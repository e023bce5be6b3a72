"""p2r_ros: P2R-Net (Pose2Room) for ROS 2, furniture layouts from human pose streams.

`from p2r_ros import Predictor, Trajectory` is the public API (docs/ARCHITECTURE.md). The names load
on first use, so that tools which never run the model (the generator, bag tools) do not import torch.

The subpackages are layers, each importing only those before it: core, model, inference, training,
synth, messages, streaming, bags, ros; `viz` and `cli` sit on top.
"""

from p2r_ros.core.lazy import lazy_attributes

__version__ = '0.1.0'
_MODULES = {'Predictor': 'inference.predictor', 'Trajectory': 'core.trajectory',
            'Layout': 'core.layout', 'Prediction': 'core.layout'}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
