"""Interaction scripts: which objects a person uses, in which order, and how.

VirtualHome's recipe, as the official code generates its programs: up to 10 targets per sequence, each
used exactly once in a random order, one interaction per target from its class's options, and for
put-in and put-on a detour first to grab a small thing from somewhere else in the room. Its
sequences average 7.86 targets (paper, supplementary), so the count is drawn to match that mean.
"""

from collections import Counter

import numpy as np

from p2r_ros.core.actions import GRAB, INTERACTIONS
from p2r_ros.core.checks import require_count
from p2r_ros.synth.furniture import FURNITURE, grab_sources, interaction_spec, options
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.scene import InteractionSpec, Room

MEAN_TARGET_SHARE = 0.786  # mean targets / max_targets where the room has enough (7.86 of 10)
CARRIED = ('put_in', 'put_on')  # interactions that need something grabbed first

# Rare interaction types are chosen more often where offered, so every type shows up in the data:
# each kind's weight is the inverse of how many classes offer it.
_OFFERED = Counter(kind for info in FURNITURE.values() for kind in info.options)
KIND_WEIGHT: dict[str, float] = {kind: 1.0 / _OFFERED[kind] for kind in INTERACTIONS}


def target_count(max_targets: int, rng: np.random.Generator) -> int:
    """How many targets a script aims for: 1..max_targets with mean ~0.786 * max_targets."""
    require_count(max_targets, 'max_targets')
    shortfall = rng.poisson((1.0 - MEAN_TARGET_SHARE) * max_targets)
    return int(max(1, max_targets - shortfall))


def plan_script(room: Room, nav: Navigator, rng: np.random.Generator,
                max_targets: int = 10, cap: int | None = None) -> list[InteractionSpec]:
    """Ordered interaction specs, detour grabs included, all reachable from the doors' free space.

    cap: at most this many targets (a sequence of a few interactions, or none), whatever
    max_targets allows; None draws VirtualHome's count alone.

    Targets are drawn without replacement, rarer classes in the room favoured (a kitchen's five
    cabinets do not crowd out its fridge); an object that offers no feasible interaction here is
    passed over for the next one, so the script is shorter only when the room runs out of objects.
    """
    if not isinstance(room, Room):
        raise ValueError(f'room must be a Room, got {type(room).__name__}')
    if not isinstance(nav, Navigator) or nav.room is not room:
        raise ValueError('nav must be a Navigator built for this room')
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy Generator, got {type(rng).__name__}')
    require_count(max_targets, 'max_targets')
    candidates = [i for i, item in enumerate(room.items) if item.interactable]
    if not candidates:
        return []
    want = min(target_count(max_targets, rng), len(candidates))
    if cap is not None:
        want = min(want, cap)
        if want == 0:
            return []
    same = Counter(room.items[i].label for i in candidates)
    weights = np.array([1.0 / np.sqrt(same[room.items[i].label]) for i in candidates])
    sources = grab_sources(room)
    specs: list[InteractionSpec] = []
    found = 0
    for k in _weighted_order(weights, rng):
        steps = _interact(room, nav, candidates[k], sources, rng)
        if steps:
            specs += steps
            found += 1
            if found == want:
                break
    return specs


def _weighted_order(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random permutation where heavier entries tend to come first (weighted draw, no return)."""
    keys = np.log(rng.uniform(size=len(weights))) / weights
    return np.argsort(-keys, kind='stable')


def _interact(room: Room, nav: Navigator, index: int, sources: list[int],
              rng: np.random.Generator) -> list[InteractionSpec] | None:
    """The specs for using one target: a grab first for carried kinds; None if nothing works."""
    kinds = options(room.items[index].label)
    weights = np.array([KIND_WEIGHT[kind] for kind in kinds])
    for k in _weighted_order(weights, rng):
        spec = interaction_spec(room, index, kinds[k], rng, nav=nav)
        if spec is None:
            continue
        if kinds[k] not in CARRIED:
            return [spec]
        grab = _grab(room, nav, index, sources, rng)
        if grab is not None:
            return [grab, spec]
    return None


def _grab(room: Room, nav: Navigator, target: int, sources: list[int],
          rng: np.random.Generator) -> InteractionSpec | None:
    """A detour grab at a random grabbable spot other than the target, as VirtualHome does."""
    for source in rng.permutation([s for s in sources if s != target]):
        spec = interaction_spec(room, int(source), GRAB, rng, is_target=False, nav=nav)
        if spec is not None:
            return spec
    return None
