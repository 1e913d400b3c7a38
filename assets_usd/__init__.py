"""The robots as data: ``specs/*.toml`` (the source of truth) and the ``*.usda`` files generated from them."""

from pathlib import Path

ASSET_DIR = Path(__file__).resolve().parent
SPEC_DIR = ASSET_DIR / "specs"


def robot_names() -> list[str]:
    """The library's robots: one ``<name>.usda`` each."""
    return sorted(p.stem for p in ASSET_DIR.glob("*.usda"))
