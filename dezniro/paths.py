"""Where the repository's data lives. The package is installed in editable mode from the repository."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = REPO_ROOT / "assets"
SCENARIOS_DIR = REPO_ROOT / "scenarios"
