"""Where the models and the scenario files live.

In the repository they are ``assets/`` and ``scenarios/`` beside the package (an editable install reads them
there); a wheel carries the same folders inside the package, as ``dezniro/assets`` and ``dezniro/scenarios``
(``[tool.setuptools.package-dir]`` in pyproject.toml), so an installed dezniro runs from any folder.
"""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    """The folder ``name`` inside the installed package if it is there (a wheel), else the repository's."""
    inside = PACKAGE_DIR / name
    return inside if inside.is_dir() else PACKAGE_DIR.parent / name


ASSETS_DIR = _data_dir("assets")
SCENARIOS_DIR = _data_dir("scenarios")
