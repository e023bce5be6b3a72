"""P2R-Net: the network (p2rnet), its training targets and losses (loss), and box decoding."""

from p2r_ros.model.decode import (
    DecodeConfig,
    Detections,
    class_sizes,
    decode_boxes,
    passing_objectness,
    sizes_from_json,
    sizes_to_json,
)
from p2r_ros.model.loss import LOSS_TERMS, LossConfig, compute_loss
from p2r_ros.model.p2rnet import (
    PRESETS,
    BoxOutputs,
    Encoding,
    P2RNet,
    P2RNetConfig,
    TrainConfig,
    count_parameters,
    fold_batch_norms,
)

__all__ = [
    'LOSS_TERMS', 'PRESETS', 'BoxOutputs', 'DecodeConfig', 'Detections', 'Encoding', 'LossConfig',
    'P2RNet', 'P2RNetConfig', 'TrainConfig', 'class_sizes', 'compute_loss', 'count_parameters',
    'decode_boxes', 'fold_batch_norms', 'passing_objectness', 'sizes_from_json', 'sizes_to_json',
]
