"""The object classes P2R-Net predicts: the paper's 17, in one fixed order used everywhere.

The official code carries 22 labels, but five of them (bathtub, closet, garbagecan, washingmachine,
window) never occur in its data (notes/official-implementation.md §1.7), so we keep only the 17 that do.
The index of a class in CLASSES is its id in model outputs, files and colour palettes.
"""

CLASSES: tuple[str, ...] = (
    'bed', 'bench', 'bookshelf', 'cabinet', 'chair', 'desk', 'dishwasher', 'faucet', 'fridge',
    'lamp', 'microwave', 'monitor', 'nightstand', 'sofa', 'stove', 'toilet', 'computer',
)
NUM_CLASSES: int = len(CLASSES)
CLASS_INDEX: dict[str, int] = {name: i for i, name in enumerate(CLASSES)}


def class_index(name: str) -> int:
    """Id of a class name; a ValueError names the unknown class."""
    try:
        return CLASS_INDEX[name]
    except KeyError:
        raise ValueError(f'unknown class {name!r}; known: {", ".join(CLASSES)}') from None
