"""The dataset card: the statistics the paper's supplementary shows, from a dataset's manifest."""

from pathlib import Path

import numpy as np

from p2r_ros.core.actions import INTERACTIONS
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.files import atomic_output

# The paper's VirtualHome data (its supplementary material, and the official code's dataset).
PAPER = {'sequences': 13913, 'rooms': 28, 'targets_per_sequence': 7.86, 'frames_per_sequence': 509,
         'fps': 5}


def card_statistics(manifest: dict) -> dict:
    """Per-sequence lengths and target counts, and the class and interaction frequencies."""
    frames = np.array([f for shard in manifest['shards'] for f in shard['frames']], dtype=float)
    targets = np.array([t for shard in manifest['shards'] for t in shard['targets']], dtype=int)
    return {
        'sequences': len(frames),
        'rooms': manifest['counts']['rooms'],
        'room_kinds': _count(manifest['rooms'].values()),
        'fps': manifest['fps'],
        'frames': frames,
        'targets': targets,
        'classes': {c: manifest['class_histogram'].get(c, 0) for c in CLASSES},
        'interactions': {k: manifest['interaction_histogram'].get(k, 0) for k in INTERACTIONS},
        'stops': manifest.get('stop_histogram', {}),  # datasets older than it have none
        'behaviour': manifest.get('behaviour', 1),
        'failed': manifest['counts']['failed_sequences'],
    }


def _count(values: object) -> dict[str, int]:
    counts: dict[str, int] = {}
    for value in values:
        counts[value] = counts.get(value, 0) + 1
    return dict(sorted(counts.items()))


def card_markdown(stats: dict) -> str:
    """The card as markdown, our statistics beside the paper's."""
    frames, targets = stats['frames'], stats['targets']
    seconds = frames / stats['fps']
    at5 = seconds * PAPER['fps']  # lengths in the paper's 5 fps frames, whatever we stored
    lines = [
        '| statistic | this dataset | paper (VirtualHome) |', '|---|---|---|',
        f'| sequences | {stats["sequences"]} | {PAPER["sequences"]} |',
        f'| rooms | {stats["rooms"]} | {PAPER["rooms"]} |',
        f'| targets per sequence, mean | {targets.mean():.2f} | {PAPER["targets_per_sequence"]} |',
        f'| frames per sequence at 5 fps, mean | {at5.mean():.0f} | {PAPER["frames_per_sequence"]} |',
        f'| length in seconds, median [5th-95th pct] | {np.median(seconds):.0f} '
        f'[{np.percentile(seconds, 5):.0f}-{np.percentile(seconds, 95):.0f}] | ~102 (mean) |',
        f'| sequences dropped by the validity checks | {stats["failed"]} | - |',
        f'| behaviour profile (p2r_ros.synth.behaviour) | {stats["behaviour"]} | 1 |',
        *([f'| stops that use nothing (pauses), share | {_pause_share(stats["stops"])} | 0 |']
          if stats['stops'] else []),
        '', '| room kind | rooms |', '|---|---|',
        *[f'| {k} | {v} |' for k, v in stats['room_kinds'].items()],
        '', '| targets per sequence | sequences |', '|---|---|',
        *[f'| {k} | {int((targets == k).sum())} |' for k in range(targets.max(initial=0) + 1)],
        '', '| class | target instances |', '|---|---|',
        *[f'| {k} | {v} |' for k, v in stats['classes'].items()],
        '', '| interaction | count |', '|---|---|',
        *[f'| {k} | {v} |' for k, v in stats['interactions'].items()],
        *(['', '| stop | count |', '|---|---|', *[f'| {k} | {v} |' for k, v in stats['stops'].items()]]
          if stats['stops'] else []),
    ]
    return '\n'.join(lines) + '\n'


def _pause_share(stops: dict[str, int]) -> str:
    total = sum(stops.values())
    return f'{stops.get("pause", 0) / total:.2f}' if total else '-'


def plot_card(stats: dict, out: Path) -> None:
    """Histograms of length, objects per sequence, class and interaction frequencies."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    axes[0, 0].hist(stats['frames'] / stats['fps'], bins=30, color='tab:blue')
    axes[0, 0].set(title='sequence length', xlabel='seconds', ylabel='sequences')
    counts = np.bincount(stats['targets'], minlength=11)
    axes[0, 1].bar(np.arange(len(counts)), counts, color='tab:orange')
    axes[0, 1].set(title='objects per sequence', xlabel='targets', ylabel='sequences')
    axes[1, 0].bar(list(stats['classes']), list(stats['classes'].values()), color='tab:green')
    axes[1, 0].set(title='class frequency', ylabel='target instances')
    axes[1, 1].bar(list(stats['interactions']), list(stats['interactions'].values()),
                   color='tab:purple')
    axes[1, 1].set(title='interaction frequency', ylabel='count')
    for ax in axes[1]:
        ax.tick_params(axis='x', rotation=60)
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=100)
    plt.close(fig)


def write_card(root: Path, manifest: dict) -> str:
    """Write card.md and card.png into the dataset directory; return the markdown."""
    stats = card_statistics(manifest)
    text = f'# Dataset card: {root.name}\n\n![statistics](card.png)\n\n' + card_markdown(stats)
    with atomic_output(root / 'card.md') as tmp:
        tmp.write_text(text)
    plot_card(stats, root / 'card.png')
    return text
