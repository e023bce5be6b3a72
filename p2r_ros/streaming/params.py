"""p2r_node's parameters, defined once: the node declares them, offline bag processing reads them.

Each parameter says whether it may change while the node runs (`live`) and its range; the functions
below turn a complete set of values into the pipeline objects, so the live node and `p2r predict BAG`
configure themselves from the same names, defaults and checks. A parameter that configures a
component (the window, the stream settings, the marker style) takes its default from that
component, and config/p2r_node.yaml is written from this table (`p2r params`), so every default
is written once.
"""

import inspect
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from p2r_ros.messages.markers import MARKER_ARRAY_TYPE, MarkerStyle
from p2r_ros.streaming.confirm import ConfirmSettings
from p2r_ros.streaming.errors import ParameterError
from p2r_ros.streaming.scene_map import MapSettings
from p2r_ros.streaming.stream import PoseSource, StreamSettings
from p2r_ros.streaming.window import PoseWindow

NODE_NAME = 'p2r_node'


def _default(component: type, argument: str) -> object:
    """The default a component's constructor gives an argument: the one place it is written."""
    return inspect.signature(component).parameters[argument].default



@dataclass(frozen=True)
class Param:
    """One node parameter: its default, what it is for, and whether it may change while running."""

    name: str
    default: object
    description: str
    live: bool = True
    low: float | None = None
    high: float | None = None


PARAMS: tuple[Param, ...] = (
    # Input: fixed for the life of the node, since they decide what the subscription is.
    Param('input_type', 'pose_array', 'pose_array (geometry_msgs/PoseArray on skeleton/poses) or '
          'k4a_marker_array (Azure Kinect body tracking MarkerArray on body_tracking_data)', live=False),
    Param('input_reliability', 'best_effort', 'input QoS reliability: best_effort accepts any publisher, '
          'reliable only reliable ones', live=False),
    Param('input_depth', 100, 'input QoS history depth: the pose callback only appends, so a deeper '
          'queue absorbs scheduling hiccups without making outputs lag', live=False, low=1, high=100_000),
    Param('layout', 'smpl22', 'source joint order: smpl22, smplx55, unity53, xsens23 or k4abt32',
          live=False),
    Param('joint_names', [''], 'the source joint order by name; overrides layout when not empty',
          live=False),
    Param('convention', 'ros', 'source axes: ros (REP 103, z up) or unity (y up, left-handed)', live=False),
    # Azure Kinect adapter.
    Param('body_id', -1, 'K4A body to follow; -1 keeps the current one, else the nearest to the sensor',
          low=-1, high=1_000_000),
    Param('world_frame', 'world', 'K4A: frame the sensor_to_world transform maps into'),
    Param('transform_source', 'parameter', 'K4A: where the sensor pose comes from: parameter '
          '(sensor_to_world) or tf (a TF lookup per message; needs tf2_ros, i.e. a real ROS install)',
          live=False),
    Param('sensor_to_world', [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
          'K4A: sensor-to-world transform [x, y, z, qx, qy, qz, qw] (no tf2 from PyPI)'),
    # The window.
    Param('window_s', 120.0, 'seconds of poses the model sees', live=False, low=1.0, high=3600.0),
    Param('max_frames', 20000, 'most frames held, whatever their span', live=False, low=2, high=1_000_000),
    Param('store_rate_hz', 30.0, 'frames stored per second at most (faster sources are thinned)',
          live=False, low=1.0, high=1000.0),
    Param('max_gap_s', _default(PoseWindow, 'max_gap_s'),
          'a longer pause in the input starts a new window', live=False,
          low=0.1, high=3600.0),
    Param('jump_back_s', _default(PoseWindow, 'jump_back_s'),
          'stamps further back than this are a time jump that clears the window; '
          'nearer ones are dropped as out of order', live=False, low=0.0, high=3600.0),
    # Inference.
    Param('inference_rate_hz', 1.0, 'inference ticks per second', low=0.01, high=100.0),
    Param('min_new_frames', _default(StreamSettings, 'min_new_frames'),
          'stored frames since the last inference before the next', low=1,
          high=1_000_000),
    Param('min_window_s', _default(StreamSettings, 'min_window_s'),
          'window span needed before the first inference', low=0.0, high=3600.0),
    Param('num_samples', _default(StreamSettings, 'num_samples'),
          'sampled layouts per inference, built only while p2r/layout_samples has '
          'subscribers', low=0, high=100),
    Param('sample_seed', _default(StreamSettings, 'sample_seed'),
          'seed of the sampled layouts', low=0, high=2**31 - 1),
    Param('score_threshold', _default(StreamSettings, 'score_threshold'),
          'objectness a box needs to be published', low=0.0, high=1.0),
    Param('stale_timeout_s', _default(StreamSettings, 'stale_timeout_s'),
          'when no pose has arrived for this long, the published layouts are '
          'deleted (0 = keep them)', low=0.0, high=3600.0),
    Param('model_path', '', 'checkpoint NAME(.json|.safetensors); empty = the shipped weights',
          live=False),
    Param('device', 'cpu', 'torch device (cpu or cuda)', live=False),
    Param('threads', 1, 'torch CPU threads for inference', live=False, low=1, high=256),
    # Output.
    Param('confirm_windows', _default(ConfirmSettings, 'windows'),
          'a box is published on p2r/layout once one of this many windows before gave one of its '
          'class nearby (0 = every box as the model gives it), of those that share poses with it (a '
          'window started afresh starts afresh): a box of one window alone is mostly the newest '
          'second read as a use (2: 0.31 -> 0.10 phantom boxes a minute of window on the '
          'furniture-free real motion, for one tick of delay; docs/NODE.md)', low=0, high=100),
    Param('confirm_distance_m', _default(ConfirmSettings, 'distance_m'),
          "how close the earlier window's box of the class must be, centre to centre on the floor "
          '(as map_match_distance_m)', low=0.0, high=10.0),
    Param('output_frame', '', 'frame_id of the markers; empty = the input frame'),
    Param('box_alpha', _default(MarkerStyle, 'box_alpha'),
          'opacity of maximum-likelihood boxes', low=0.0, high=1.0),
    Param('sample_alpha', _default(MarkerStyle, 'sample_alpha'),
          'opacity of sampled-layout wireframes', low=0.0, high=1.0),
    Param('line_width', _default(MarkerStyle, 'line_width'), 'wireframe line width, m', low=0.001, high=1.0),
    Param('text_height', _default(MarkerStyle, 'text_height'), 'label text height, m', low=0.01, high=2.0),
    Param('marker_lifetime_s', _default(MarkerStyle, 'lifetime_s'),
          'marker lifetime; 0 = until replaced or deleted', low=0.0,
          high=3600.0),
    Param('diagnostics_period_s', 1.0, 'seconds between /diagnostics messages', live=False,
          low=0.1, high=3600.0),
    # The scene map (streaming/scene_map.py): every object used, remembered across windows.
    Param('map_file', '', 'scene map JSON, loaded at start-up and saved atomically after every '
          'change (and by ~/save_map), so a restart loses nothing; empty = kept in memory only',
          live=False),
    Param('map_match_iou', _default(MapSettings, 'match_iou'),
          "oriented-box IoU at which a window's box is a known object of its class (the decoder's "
          'own NMS overlap: two boxes overlapping more are one object)', low=0.01, high=1.0),
    Param('map_match_distance_m', _default(MapSettings, 'match_distance_m'),
          'or floor distance of the centres at which it is: small boxes (a lamp, a faucet) '
          'jitter off any IoU from window to window', low=0.0, high=10.0),
    Param('map_reach_m', _default(MapSettings, 'reach_m'),
          "the pelvis this close to an object's footprint could have used it: the window covers "
          'the spot, so its boxes there (or their absence) are evidence', low=0.0, high=10.0),
    Param('map_revisit_s', _default(MapSettings, 'revisit_s'),
          'away this long, the next approach is a new episode: overlapping windows see one stay '
          'a hundred times, and each episode moves the belief once', low=0.1, high=3600.0),
    Param('map_dwell_s', _default(MapSettings, 'dwell_s'),
          'an episode this short that gave no box is walking past, no miss: the model only sees '
          'furniture that is used, and a short use often gives no box (30 s: map mAP@0.25 0.378 '
          'and recall 0.45 on the seven house walks of docs/SCENE_MAP.md, 0.372 and 0.44 at 10 s)',
          low=0.0, high=3600.0),
    Param('map_support_s', _default(MapSettings, 'support_s'),
          'the windows of an episode must give its box this long (each window counting the time '
          'since the one before) for a hit, and each doubling of this plus the support is one hit '
          'more: a phantom box lasts a few windows of the hundred that hold one stay (10 s: no '
          'object on the furniture-free real files of docs/SCENE_MAP.md, 25 at 0 s); a box is held '
          'at most window_s, so a shorter window wants less', low=0.0, high=3600.0),
    Param('map_pass_margin_m', _default(MapSettings, 'pass_margin_m'),
          'the footprint is shrunk by this before an upright pelvis inside it refutes the object '
          '(the box error of a good box)', low=0.0, high=2.0),
    Param('map_upright_share', _default(MapSettings, 'upright_share'),
          "pelvis height over the feet, as a share of the person's standing height, that counts as "
          'walking through, not sitting on', low=0.05, high=1.0),
    Param('map_hit', _default(MapSettings, 'hit'),
          'belief update of an episode with a matching box, as a probability (log-odds added)',
          low=0.501, high=0.999),
    Param('map_miss', _default(MapSettings, 'miss'),
          'belief update of an episode within reach with no box: weak, since the model misses most '
          'real objects in most windows (0.45: map mAP@0.25 0.378 on the seven house walks of '
          'docs/SCENE_MAP.md; 0.3: 0.376)', low=0.001, high=0.499),
    Param('map_pass_through', _default(MapSettings, 'pass_through'),
          'belief update of an upright crossing of the footprint: strong, nobody walks through '
          'furniture; one crossing refutes an object seen once', low=0.001, high=0.499),
    Param('map_initial', _default(MapSettings, 'initial'),
          "a new object's belief before its first episode counts: as likely as not",
          low=0.001, high=0.999),
    Param('map_delete_below', _default(MapSettings, 'delete_below'),
          'an object whose belief falls below this is refuted: removed and its markers deleted',
          low=0.001, high=0.999),
    Param('map_publish_above', _default(MapSettings, 'publish_above'),
          'objects at this belief or more are shown on p2r/scene (one hit from the initial 0.5 '
          'gives 0.7)', low=0.001, high=0.999),
    Param('map_max_belief', _default(MapSettings, 'max_belief'),
          'beliefs stop here, so an object used for hours still falls after a few contrary '
          'episodes', low=0.001, high=0.999),
)
PARAM_BY_NAME = {p.name: p for p in PARAMS}
STYLE_PARAMS = {'box_alpha': 'box_alpha', 'sample_alpha': 'sample_alpha', 'line_width': 'line_width',
                 'text_height': 'text_height', 'marker_lifetime_s': 'lifetime_s'}
SETTINGS_PARAMS = {f.name for f in fields(StreamSettings)}
MAP_PARAMS = {f'map_{f.name}': f.name for f in fields(MapSettings)}
CONFIRM_PARAMS = {f'confirm_{f.name}': f.name for f in fields(ConfirmSettings)}
# The message type each input_type subscribes to, by its ROS name (as a bag and the graph name it).
INPUT_TYPES = {'pose_array': 'geometry_msgs/msg/PoseArray', 'k4a_marker_array': MARKER_ARRAY_TYPE}
CHOICES = {'input_type': tuple(INPUT_TYPES),
           'input_reliability': ('best_effort', 'reliable'), 'convention': ('ros', 'unity'),
           'transform_source': ('parameter', 'tf')}


# Names that must name something: an empty world frame would stamp every K4A frame with no frame.
NON_EMPTY = ('world_frame', 'device')


def check_value(name: str, value: object) -> str | None:
    """Why a parameter's value is unusable, or None: its type (a float parameter also takes an
    integer), its range, its choices, and a name that may not be empty. The live node's
    descriptors enforce the same ranges; a parameter file read offline gets them here. The rest
    is checked by the objects the values configure.
    """
    param = PARAM_BY_NAME[name]
    expected = type(param.default)
    numeric = isinstance(value, int | float) and not isinstance(value, bool)
    if expected is float and not numeric or expected is int and not (numeric and isinstance(value, int)) \
            or expected in (str, list) and not isinstance(value, expected):
        return f'{name} must be {_KINDS[expected]}, got {value!r}'
    if param.low is not None and not param.low <= value <= param.high:
        return f'{name} must be within [{param.low:g}, {param.high:g}], got {value!r}'
    if name in CHOICES and value not in CHOICES[name]:
        return f'{name} must be one of {", ".join(CHOICES[name])}, got {value!r}'
    if name in NON_EMPTY and not value:
        return f'{name} may not be empty'
    return None


_KINDS = {float: 'a number', int: 'an integer', str: 'a string', list: 'a list'}


def defaults() -> dict[str, object]:
    """Every parameter at its default."""
    return {p.name: p.default for p in PARAMS}


def _yaml_value(value: object) -> str:
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    if isinstance(value, str):
        return value or "''"
    return repr(value)


def params_file_text() -> str:
    """config/p2r_node.yaml: every parameter at its default, with what it is for above it."""
    lines = [f'# {NODE_NAME} parameters (docs/NODE.md), written by `p2r params`. Load with',
             f'#   {NODE_NAME} --ros-args --params-file config/p2r_node.yaml',
             '# "fixed" parameters are read once at start-up; the others can be changed while the node',
             '# runs (ros2 param set, or the SetParameters service); values out of range are rejected',
             '# with a reason.',
             f'{NODE_NAME}:', '  ros__parameters:']
    for param in PARAMS:
        comment = ('' if param.live else 'fixed; ') + param.description
        lines += textwrap.wrap(comment, 106, initial_indent='    # ', subsequent_indent='    # ')
        lines.append(f'    {param.name}: {_yaml_value(param.default)}')
    return '\n'.join(lines) + '\n'


def load_params_file(path: str | Path) -> dict[str, object]:
    """Defaults overridden by a ROS parameter file's `p2r_node: ros__parameters:` block."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f'cannot read parameter file {path}: {error}') from None
    block = (data or {}).get(NODE_NAME, {}).get('ros__parameters') if isinstance(data, dict) else None
    if not isinstance(block, dict):
        raise ParameterError(f'{path} has no "{NODE_NAME}: ros__parameters:" block')
    unknown = sorted(set(block) - set(PARAM_BY_NAME) - {'use_sim_time'})
    if unknown:
        raise ParameterError(f'{path}: unknown p2r_node parameters {unknown}')
    values = defaults()
    values.update({k: v for k, v in block.items() if k in PARAM_BY_NAME})
    try:
        check_values(values)
    except ValueError as error:
        raise ParameterError(f'{path}: {error}') from None
    return values


def check_values(values: Mapping[str, object]) -> None:
    """A ValueError with the reason of the first unusable value of a complete parameter set."""
    for name, value in values.items():
        reason = check_value(name, value)
        if reason:
            raise ParameterError(reason)


def make_source(values: Mapping[str, object]) -> PoseSource:
    """How source frames become canonical joints."""
    names = [n for n in values['joint_names'] if n]
    layout = values['layout'] if values['input_type'] == 'pose_array' else 'k4abt32'
    return PoseSource(layout, values['convention'], names)


def make_window(values: Mapping[str, object]) -> PoseWindow:
    """The pose window the parameters describe."""
    return PoseWindow(values['window_s'], values['max_frames'], 1.0 / values['store_rate_hz'],
                      values['max_gap_s'], values['jump_back_s'])


def make_settings(values: Mapping[str, object]) -> StreamSettings:
    """When inference runs and what it returns."""
    return StreamSettings(**{k: values[k] for k in SETTINGS_PARAMS})


def make_map_settings(values: Mapping[str, object]) -> MapSettings:
    """How windows update the scene map."""
    return MapSettings(**{field: values[name] for name, field in MAP_PARAMS.items()})


def make_confirm_settings(values: Mapping[str, object]) -> ConfirmSettings:
    """Which boxes of a window are published (streaming.confirm)."""
    return ConfirmSettings(**{field: values[name] for name, field in CONFIRM_PARAMS.items()})


def make_style(values: Mapping[str, object]) -> MarkerStyle:
    """How layouts look as markers."""
    return MarkerStyle(**{field: values[name] for name, field in STYLE_PARAMS.items()})
