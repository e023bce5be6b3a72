"""How the generator's people behave and how their rooms are furnished, one profile per version.

Profile 1 is the VirtualHome recipe the first datasets followed: every stop is an interaction,
7.86 targets per sequence, short upright sits, brief lying, and every room furnished by the same
count ranges. Real people are not like that (docs/DATASET.md, "Behaviour"), and a model trained on
it reports furniture at every pause, so profile 2 adds what homes are mostly made of: sequences
with no, one, a few or many interactions, pauses with no object (standing, phone in hand,
turning on the spot, picking something off the floor, sitting or lying on the floor), seats held
for seconds to minutes with reclined trunks and hands anywhere, slower sit-to-stand, lying on the
side, and rooms from sparse to full with stools, low benches and long sofas. The figures are
those of docs/DATASET.md's sources (design/GENERATOR_FACTS.md). Profile 3 is profile 2 with more
of the motion that looks like a seat and is none: squats on the spot (the pelvis as low as on a
bench, but over the feet) and reaches up into free space, and a few more pauses per interaction.
Profile 4 is profile 3 with exercise at free spots (p2r_ros.synth.exercise: kicks, knee lifts,
throws, stretches, jogging on the spot or round a circle), the sport and gym motion of real
recordings that the earlier profiles never made and the model read as furniture use. Profile 5
is profile 4 with people as they stand: knees soft by 6-30 degrees when standing and walking
(real recordings stand at 20-30, the earlier profiles at 6). Profile 6 is profile 5 sitting as
sit-to-stand studies describe: the pelvis stays over the feet until the knees have bent on the way
down, and is forward over them again by half of the stand-up, rather than travelling back and up
at the same pace as VirtualHome's characters do. It is not a replacement for profile 5: the demo
trajectory sits the VirtualHome way, and the shipped model trains on both (docs/MODEL.md).

Every profile stays exactly reproducible: its code paths draw the same random numbers as before
the later profiles existed, so `--behaviour 1` or `2` rebuilds an old dataset byte for byte.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from p2r_ros.synth.body import Body

# What a non-interaction stop is (p2r_ros.synth.pauses): standing, facing anywhere (turning on the
# spot, looking around, a phone in the hand), picking something off the floor, sitting or lying
# on it, squatting, reaching up where there is no furniture. Kinds are only ever appended: a
# profile's zero weights for later kinds leave its random draws as they were.
PAUSE_KINDS: tuple[str, ...] = ('stand', 'floor_pick', 'floor_sit', 'floor_lie', 'squat',
                                'reach_high', 'exercise')


@dataclass(frozen=True)
class Behaviour:
    """The knobs one generator profile turns; see the module docstring for the profiles."""

    version: int
    # Probabilities of a sequence's interaction count being 0, 1, 2-3 or the VirtualHome count.
    target_mix: tuple[float, float, float, float]
    pause_rate: float  # mean non-interaction stops per interaction (Poisson)
    pause_weights: tuple[float, ...]  # over PAUSE_KINDS
    pause_s: tuple[float, float]  # duration of a standing pause, log-uniform
    seated_s: dict[str, tuple[float, float]]  # interaction durations redrawn log-uniform, by kind
    sit_down_s: tuple[float, float]
    stand_up_s: tuple[float, float]
    recline: tuple[float, float]  # rad, extra trunk lean back when seated (0-30 degrees)
    side_lying_p: float  # share of lying on the side rather than the back
    seated_hands_p: tuple[float, float, float, float]  # thighs, lap, phone at the chest, armrests
    sparse_room_p: float  # share of rooms that get only the least of every optional object
    furniture: int  # the key of the furniture table rooms draw from (synth.furniture.TABLES)
    stand_knee: tuple[float, float] = (0.1, 0.1)  # rad, a person's standing knee flexion, uniform
    # Shares of a sit-down before the pelvis starts back over the seat, and of a stand-up by
    # which it is forward over the feet again (0 and 0.85: back and down, forward and up together).
    hip_delay: float = 0.0
    hip_lead: float = 0.85

    @property
    def has_pauses(self) -> bool:
        """Whether sequences stop where there is nothing to use."""
        return self.pause_rate > 0.0

    def target_cap(self, rng: np.random.Generator) -> int | None:
        """The most interactions this sequence may have, or None for the VirtualHome count."""
        if self.target_mix[-1] == 1.0:  # always the VirtualHome count: nothing to draw
            return None
        band = int(rng.choice(4, p=self.target_mix))
        return (0, 1, int(rng.integers(2, 4)), None)[band]

    def pause_count(self, interactions: int, rng: np.random.Generator) -> int:
        """Non-interaction stops in a sequence; at least one when nothing is used at all."""
        count = int(rng.poisson(self.pause_rate * max(interactions, 1)))
        return max(count, 1) if interactions == 0 else count

    def pause_kind(self, rng: np.random.Generator) -> str:
        """One of PAUSE_KINDS."""
        return PAUSE_KINDS[int(rng.choice(len(PAUSE_KINDS), p=self.pause_weights))]

    def person(self, body: Body, rng: np.random.Generator) -> Body:
        """The body with its standing knee flexion drawn from stand_knee (no draw when the range
        is one value, so profiles before 5 keep their random numbers).
        """
        low, high = self.stand_knee
        knee = low if low == high else float(rng.uniform(low, high))
        return body if knee == body.stand_knee else dataclasses.replace(body, stand_knee=knee)

    def redraw_duration(self, kind: str, duration_s: float, rng: np.random.Generator) -> float:
        """A seated or lying interaction held from seconds to minutes (log-uniform)."""
        if kind not in self.seated_s:
            return duration_s
        return log_uniform(rng, *self.seated_s[kind])


def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """A duration drawn uniformly in log between low and high: seconds and minutes alike."""
    return float(np.exp(rng.uniform(np.log(low), np.log(high))))


VIRTUALHOME = Behaviour(
    version=1, target_mix=(0.0, 0.0, 0.0, 1.0), pause_rate=0.0, pause_weights=(1.0, 0, 0, 0, 0, 0, 0),
    pause_s=(1.0, 1.0), seated_s={}, sit_down_s=(1.1, 1.6), stand_up_s=(1.0, 1.5),
    recline=(0.0, 0.0), side_lying_p=0.0, seated_hands_p=(1.0, 0.0, 0.0, 0.0),
    sparse_room_p=0.0, furniture=1)

HOUSEHOLD = Behaviour(
    version=2, target_mix=(0.12, 0.25, 0.25, 0.38), pause_rate=1.2,
    pause_weights=(0.55, 0.2, 0.12, 0.13, 0.0, 0.0, 0.0), pause_s=(2.0, 40.0),
    seated_s={'sit': (3.0, 75.0), 'lie': (8.0, 75.0), 'type': (5.0, 60.0)},
    sit_down_s=(1.0, 2.5), stand_up_s=(1.0, 2.5), recline=(0.0, 0.52), side_lying_p=0.4,
    seated_hands_p=(0.4, 0.25, 0.2, 0.15), sparse_room_p=0.35, furniture=2)

ACTIVE_HOUSEHOLD = dataclasses.replace(
    HOUSEHOLD, version=3, pause_rate=1.5, pause_weights=(0.38, 0.14, 0.1, 0.1, 0.18, 0.1, 0.0))

EXERCISING_HOUSEHOLD = dataclasses.replace(
    ACTIVE_HOUSEHOLD, version=4, pause_rate=1.7,
    pause_weights=(0.32, 0.13, 0.08, 0.09, 0.15, 0.09, 0.14))

NATURAL_HOUSEHOLD = dataclasses.replace(
    EXERCISING_HOUSEHOLD, version=5, stand_knee=(0.1, 0.52))

NATURAL_SITTING = dataclasses.replace(NATURAL_HOUSEHOLD, version=6, hip_delay=0.35, hip_lead=0.5)

PROFILES: dict[int, Behaviour] = {b.version: b for b in (VIRTUALHOME, HOUSEHOLD, ACTIVE_HOUSEHOLD,
                                                         EXERCISING_HOUSEHOLD, NATURAL_HOUSEHOLD,
                                                         NATURAL_SITTING)}
LATEST = max(PROFILES)


def behaviour(version: int) -> Behaviour:
    """The profile of a generator behaviour version; a ValueError names the known ones."""
    if version not in PROFILES:
        raise ValueError(f'unknown behaviour version {version!r}; known: '
                         f'{", ".join(map(str, PROFILES))}')
    return PROFILES[version]
