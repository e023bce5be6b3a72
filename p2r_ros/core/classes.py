"""The object classes P2R-Net predicts: the paper's 17, in one fixed order used everywhere.

The official code carries 22 labels, but five of them (bathtub, closet, garbagecan, washingmachine,
window) never occur in its data (docs/DEPARTURES.md), so we keep only the 17 that do.
The index of a class in CLASSES is its id in model outputs, files and colour palettes.
"""

CLASSES: tuple[str, ...] = (
    'bed', 'bench', 'bookshelf', 'cabinet', 'chair', 'desk', 'dishwasher', 'faucet', 'fridge',
    'lamp', 'microwave', 'monitor', 'nightstand', 'sofa', 'stove', 'toilet', 'computer',
)
NUM_CLASSES: int = len(CLASSES)
CLASS_INDEX: dict[str, int] = {name: i for i, name in enumerate(CLASSES)}

# The classes people sit or lie on: what belongs under a seated pelvis.
SEAT_CLASSES: frozenset[str] = frozenset({'bed', 'bench', 'chair', 'sofa', 'toilet'})

# The seat classes the model may call a box only where a body sat or lay over it
# (DecodeConfig.seat_evidence). Not the toilet: its lid is opened and closed standing, and the
# model tells a toilet by that alone.
RESTED_ON_CLASSES: frozenset[str] = SEAT_CLASSES - {'toilet'}

# The classes a seated person puts their feet under (a desk's knee space): every other class
# that is not rested on holds no foot (DecodeConfig.free_path).
KNEE_SPACE_CLASSES: frozenset[str] = frozenset({'desk'})

# The classes whose objects stand on the floor: always in the generator's rooms (which put
# faucets, microwaves and monitors on other furniture, and lamps and computers on either), and
# almost always in homes. Decoding sets a box of these classes down on the floor when its bottom
# is near it (DecodeConfig.floor_gap), which the network alone gets wrong by ~10 cm.
FLOOR_CLASSES: frozenset[str] = frozenset({
    'bed', 'bench', 'bookshelf', 'cabinet', 'chair', 'desk', 'dishwasher', 'fridge',
    'nightstand', 'sofa', 'stove', 'toilet',
})


def class_index(name: str) -> int:
    """Id of a class name; a ValueError names the unknown class."""
    try:
        return CLASS_INDEX[name]
    except KeyError:
        raise ValueError(f'unknown class {name!r}; known: {", ".join(CLASSES)}') from None

# One colour per class (matplotlib's tab20 without its last three entries), as RGB in [0, 1]:
# the same class looks the same in renders, RViz markers and docs.
CLASS_COLORS: dict[str, tuple[float, float, float]] = dict(zip(CLASSES, (
    (0.122, 0.467, 0.706), (0.682, 0.780, 0.910), (1.000, 0.498, 0.055), (1.000, 0.733, 0.471),
    (0.173, 0.627, 0.173), (0.596, 0.875, 0.541), (0.839, 0.153, 0.157), (1.000, 0.596, 0.588),
    (0.580, 0.404, 0.741), (0.773, 0.690, 0.835), (0.549, 0.337, 0.294), (0.769, 0.612, 0.580),
    (0.890, 0.467, 0.761), (0.969, 0.714, 0.824), (0.498, 0.498, 0.498), (0.780, 0.780, 0.780),
    (0.737, 0.741, 0.133),
), strict=True))
