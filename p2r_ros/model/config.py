"""The sizes and schedules of P2R-Net, read from config/model_<preset>.yaml and nowhere else.

Every field of every section must be given in the preset (no defaults in code), so that a number
is written down in one place, and a checkpoint's copy of a section rebuilds exactly what it was
trained as; a checkpoint older than a field is completed before it gets here
(p2r_ros.inference.checkpoint.UPGRADES).
"""

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import ClassVar, Self

from p2r_ros.core.checks import is_integer, require_count
from p2r_ros.core.resources import load_config

PRESETS: tuple[str, ...] = ('small', 'paper')


def preset_section(name: str, section: str) -> dict:
    """The mapping under `section` in config/model_<name>.yaml."""
    if name not in PRESETS:
        raise ValueError(f'unknown model preset {name!r}; known: {", ".join(PRESETS)}')
    data = load_config(f'model_{name}.yaml')
    if not isinstance(data.get(section), dict):
        raise ValueError(f'model preset {name!r} has no {section!r} mapping')
    return data[section]


def _coerce(value: object, kind: object, where: str) -> object:
    """A YAML value as the dataclass field type `kind`, or a ValueError naming the field."""
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = is_integer(value)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    else:  # tuple[int, ...], the only container a preset holds
        ok = (isinstance(value, list | tuple)
              and all(is_integer(v) for v in value))
        value = tuple(value) if ok else value
    if not ok:
        raise ValueError(f'{where} must be of type {getattr(kind, "__name__", kind)}, '
                         f'got {value!r}')
    return value


class PresetSection:
    """A frozen dataclass filled from one section of a model preset, every field given there."""

    SECTION: ClassVar[str] = ''

    @classmethod
    def from_mapping(cls, data: Mapping[str, object], where: str = 'config') -> Self:
        """Build from a mapping of field name to value, rejecting unknown and missing keys."""
        if not isinstance(data, Mapping):
            raise ValueError(f'{where} must be a mapping, got {type(data).__name__}')
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        missing = [n for n in names if n not in data]
        if unknown:
            raise ValueError(f'{where} has unknown keys {unknown}; known: {names}')
        if missing:
            raise ValueError(f'{where} lacks keys {missing}')
        return cls(**{f.name: _coerce(data[f.name], f.type, f'{where}.{f.name}')
                      for f in fields(cls)})

    @classmethod
    def from_preset(cls, name: str) -> Self:
        """The section of preset `name` ('small' or 'paper'); unknown names raise ValueError."""
        return cls.from_mapping(preset_section(name, cls.SECTION), f'model_{name}.{cls.SECTION}')


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class P2RNetConfig(PresetSection):
    """Network sizes. Paper symbols: N = num_frames, d1 = pose_channels, k = temporal_neighbours,
    d2 = frame_channels, M = num_seeds, V = num_proposals, P = num_modes, N_s = num_draws.
    """

    SECTION: ClassVar[str] = 'model'

    num_frames: int
    pose_channels: int
    temporal_neighbours: int
    gcn_blocks: int
    gcn_channels: int
    temporal_kernel: int
    max_hop: int
    frame_channels: int
    num_seeds: int
    seed_time_share: float  # share of the seeds spread evenly in time rather than arc length
    seed_min_path: float  # metres: a root path shorter than this counts as standing still
    num_proposals: int
    cluster_radius: float
    cluster_size: int
    head_channels: int
    num_modes: int
    num_draws: int
    scene_context: bool  # proposals also see the whole window's pooled features (not in the paper)
    interaction_head: bool  # a per-frame interaction head, for the evidence gate (not in the paper)

    def __post_init__(self) -> None:
        """Reject sizes the network cannot be built with, naming the field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type is int:
                require_count(value, f'P2RNetConfig.{f.name}')
        _require(self.temporal_kernel % 2 == 1,
                 f'temporal_kernel must be odd (to keep T), got {self.temporal_kernel}')
        _require(self.num_modes >= 2, f'num_modes must be at least 2, got {self.num_modes}')
        _require(self.num_proposals <= self.num_seeds,
                 f'num_proposals ({self.num_proposals}) exceeds num_seeds ({self.num_seeds})')
        _require(0.0 <= self.seed_time_share <= 1.0,
                 f'seed_time_share must be in [0, 1], got {self.seed_time_share}')
        _require(self.seed_min_path > 0.0,
                 f'seed_min_path must be positive, got {self.seed_min_path}')
        _require(self.cluster_radius > 0.0,
                 f'cluster_radius must be positive, got {self.cluster_radius}')

    @property
    def num_partitions(self) -> int:
        """K adjacency kernels of the graph convolution: self, then inward/outward per hop."""
        return 1 + 2 * self.max_hop


@dataclass(frozen=True)
class TrainConfig(PresetSection):
    """Optimiser and schedule of a preset (Adam with decoupled weight decay, step decay)."""

    SECTION: ClassVar[str] = 'train'

    batch_size: int
    lr: float
    weight_decay: float
    epochs: int
    milestones: tuple[int, ...]
    gamma: float

    def __post_init__(self) -> None:
        """Reject schedules that cannot run, naming the field."""
        _require(self.batch_size >= 1, f'batch_size must be >= 1, got {self.batch_size}')
        _require(self.lr > 0.0, f'lr must be positive, got {self.lr}')
        _require(self.weight_decay >= 0.0, f'weight_decay must be >= 0, got {self.weight_decay}')
        _require(self.epochs >= 1, f'epochs must be >= 1, got {self.epochs}')
        _require(list(self.milestones) == sorted(set(self.milestones))
                 and all(0 < m < self.epochs for m in self.milestones),
                 f'milestones must rise strictly within (0, epochs), got {self.milestones}')
        _require(0.0 < self.gamma <= 1.0, f'gamma must be in (0, 1], got {self.gamma}')
