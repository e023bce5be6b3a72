"""The training curves of a run, drawn next to its checkpoints."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only: no display on training servers or CI
import matplotlib.pyplot as plt  # noqa: E402

from p2r_ros.core.files import atomic_output  # noqa: E402


def plot_history(history: list[dict], out: str | Path) -> None:
    """Training curves of a run: the loss terms per epoch, and validation mAP."""
    fig, (loss_ax, map_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
    epochs = [entry['epoch'] + 1 for entry in history]
    for term in history[0]['loss'] if history else []:
        loss_ax.plot(epochs, [entry['loss'][term] for entry in history], marker='o',
                     linewidth=2.5 if term == 'total' else 1.2, label=term)
    loss_ax.set(xlabel='epoch', ylabel='mean training loss', yscale='log', title='training loss')
    loss_ax.legend(fontsize=8)
    for key in ('val_map@0.25', 'val_map@0.5'):
        map_ax.plot(epochs, [100 * entry[key] for entry in history], marker='o',
                    label=key.replace('val_', ''))
    map_ax.set(xlabel='epoch', ylabel='validation mAP (%)', title='validation mAP (ML layout)')
    map_ax.legend()
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=100)
    plt.close(fig)
