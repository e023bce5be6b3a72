"""The action vocabulary: what a person does in each frame, and the interactions that touch an object.

The generator labels every frame with one of ACTIONS; datasets store those ids, and the pictures
and the data card read them back, so the vocabulary lives here, below all of them.
"""

# Interactions with a target object (ground truth), and the detour grab of a small item (not).
INTERACTIONS: tuple[str, ...] = (
    'sit', 'lie', 'open_close', 'switch', 'put_in', 'put_on', 'grab_from', 'type',
)
GRAB = 'grab'

# Squats (one or several, hands free) use nothing either; appended, so older ids keep their meaning.
SQUAT = 'squat'

# Kicks, knee lifts, throws, stretches and jogging at a free spot (p2r_ros.synth.exercise).
EXERCISE = 'exercise'

# Per-frame action labels. 'walk', 'idle', 'squat' and 'exercise' happen between interactions.
ACTIONS: tuple[str, ...] = ('idle', 'walk', *INTERACTIONS, GRAB, SQUAT, EXERCISE)
ACTION_INDEX: dict[str, int] = {name: i for i, name in enumerate(ACTIONS)}
