"""Pictures (layer: presentation; matplotlib, no ROS)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, png: str | Path, dpi: int = 90) -> Path:
    """Lay out, write and close a matplotlib figure; returns the path (folders made as needed)."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
