"""matplotlib for the PNG figures of evaluation and training curves, without a screen."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (PNG, PDF, SVG... files, no screen)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path, dpi: int) -> Path:
    """``fig`` to ``path`` in the format its suffix names (png, pdf, svg...), written atomically."""
    from manyquad.files import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, lambda f: fig.savefig(f, format=path.suffix.lstrip(".").lower() or "png", dpi=dpi))
