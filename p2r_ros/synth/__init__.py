"""Procedural household-activity generator: our stand-in for the paper's VirtualHome dataset.

world (rooms, furniture, house) -> script and pauses -> path (navigation) -> body and motion
(body, poses, gait, motion) -> validity checks and samples (sequence) -> sharded dataset and its
card (dataset, card); scene holds the types passed between the stages, behaviour the profile
that says how the people act and how their rooms are furnished. `p2r generate` runs it.
"""

from p2r_ros.core.lazy import lazy_attributes

# Bumped whenever a change alters generated data, so that a dataset's manifest says what made it.
GENERATOR_VERSION = '2.4.1'

_MODULES = {
    'GenerateOptions': 'dataset',
    'default_options': 'dataset',
    'generate_dataset': 'dataset',
    'write_card': 'card',
    'GenerationError': 'sequence',
    'generate_sequence': 'sequence',
}
__all__ = ['GENERATOR_VERSION', *sorted(_MODULES)]
__getattr__ = lazy_attributes(__name__, _MODULES)
