"""The package as users install it: a wheel that carries its models and scenarios and runs from any folder."""

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def test_pyproject_lists_every_package_and_the_data():
    """The explicit package list (needed to map assets/ and scenarios/ into the package) misses none of
    dezniro's folders of modules."""
    config = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {"dezniro"} | {f"dezniro.{p.name}" for p in (REPO_ROOT / "dezniro").iterdir()
                           if p.is_dir() and any(p.glob("*.py"))}
    assert set(config["packages"]) == found | {"dezniro.assets", "dezniro.scenarios"}
    assert config["package-dir"] == {"dezniro.assets": "assets", "dezniro.scenarios": "scenarios"}


def test_the_wheel_installed_in_a_fresh_venv_runs_from_another_folder(tmp_path):
    """``pip wheel`` builds it (no network: setuptools and wheel from the project's venv); a fresh venv gets
    only the wheel (its dependencies are the project venv's, seen through a .pth file, so nothing is
    downloaded); from an empty folder, ``run-scenario --list``, ``run-scenario arm-pid`` and
    ``dezniro.run`` work, and the package they import is the wheel's, with its own assets."""
    source = tmp_path / "source"  # a copy: setuptools' build/ in the checkout could carry stale files
    for name in ("dezniro", "assets", "scenarios"):
        shutil.copytree(REPO_ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO_ROOT / name, source / name)
    dist = tmp_path / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                            "-q", "-w", str(dist), str(source)], capture_output=True, text=True, timeout=300,
                           cwd=tmp_path)
    assert build.returncode == 0, build.stderr
    (wheel,) = dist.glob("dezniro-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                              "--no-index", "-q", str(wheel)], capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "project_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(list(args), capture_output=True, text=True, timeout=300, cwd=elsewhere, env=env)

    listed = run(str(venv / "bin" / "run-scenario"), "--list")
    assert listed.returncode == 0, listed.stderr
    assert "arm-pid" in listed.stdout and "brick-pass" in listed.stdout
    ran = run(str(venv / "bin" / "run-scenario"), "arm-pid", "--no-video", "--out", "out")
    assert ran.returncode == 0, ran.stderr
    assert (elsewhere / "out" / "metrics.json").is_file()
    api = run(str(python), "-c", "import dezniro, dezniro.paths as p; r = dezniro.run('arm-pid'); "
                                 "print(r.success, dezniro.__file__, p.ASSETS_DIR, p.SCENARIOS_DIR)")
    assert api.returncode == 0, api.stderr
    success, module, assets, scenarios = api.stdout.split()
    assert success == "True"
    for path in (module, assets, scenarios):
        assert Path(path).is_relative_to(site), f"{path} is not the wheel's"
