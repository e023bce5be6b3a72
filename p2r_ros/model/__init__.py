"""P2R-Net, one module per stage: config (presets), encoder (the ST-GCN backbone), voting,
proposals, mixture (the box decoders), wired by p2rnet; the point-set operations (points) and
shared layers (layers) they use; loss (training targets and losses) and decode (network outputs
to boxes).
"""

from p2r_ros.model.config import PRESETS, P2RNetConfig, TrainConfig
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
from p2r_ros.model.p2rnet import BoxOutputs, Encoding, P2RNet, count_parameters, fold_batch_norms

__all__ = [
    'LOSS_TERMS', 'PRESETS', 'BoxOutputs', 'DecodeConfig', 'Detections', 'Encoding', 'LossConfig',
    'P2RNet', 'P2RNetConfig', 'TrainConfig', 'class_sizes', 'compute_loss', 'count_parameters',
    'decode_boxes', 'fold_batch_norms', 'passing_objectness', 'sizes_from_json', 'sizes_to_json',
]
