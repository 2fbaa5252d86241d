"""Shared fixtures, and the rule that sorts the tests into tiers. Importing dezniro first picks MuJoCo's
off-screen GL backend before mujoco loads.

The tiers (``make test-fast`` runs ``-m "not slow"``; ``make test``, what CI runs, runs both): a test is slow
when it spawns a process, opens a browser or a display, or runs a whole scenario, a sweep or a tune. Nobody
marks a test by hand: ``pytest_collection_modifyitems`` reads each test's code, the code of the fixtures it
asks for and of the helpers of its module that it calls (transitively), and marks it ``slow`` when that
code does one of these things (``SLOW_BECAUSE``). ``pytest --collect-only -q -m slow`` lists the slow tier;
each slow test carries its reason in ``item.user_properties``. ``make test`` runs the tiers on every core
with pytest-xdist; a second rule below keeps in one worker the tests of a module that listen on ports or share
a module's fixture.
"""

# isort: skip_file  (dezniro must be imported before mujoco: it chooses MuJoCo's GL backend)
import ast
import inspect
import os
import json
import re
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import dezniro  # noqa: F401  (sets MUJOCO_GL: first, before anything imports mujoco)

import mujoco
import numpy as np
import pytest

from dezniro.paths import ASSETS_DIR

# The IK's answers are kept in a folder of the test session's own (not the user's ~/.cache), shared by the
# workers, which inherit it: every test sees a cache that started empty with this session.
if "DEZNIRO_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["DEZNIRO_CACHE_DIR"] = tempfile.mkdtemp(prefix="dezniro-test-cache-")


@pytest.fixture(scope="session")
def arm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "arm3" / "scene.xml"))


def step_randomly_without_warnings(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = 1.0) -> None:
    """Step under uniform random controls within ctrlrange; no MuJoCo warning, finite state (Menagerie's test)."""
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(int(seconds / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    n = int(mujoco.mjtWarning.mjNWARNING)
    assert [data.warning[i].number for i in range(n)] == [0] * n
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


@pytest.fixture
def random_control_check() -> Callable[..., None]:
    return step_randomly_without_warnings


@pytest.fixture
def run_twice(tmp_path: Path) -> Callable[[str], tuple[Path, Path]]:
    """Run a scenario headless into two fresh folders; returns them."""
    from dezniro import runner
    from dezniro.tasks import load

    def go(name: str) -> tuple[Path, Path]:
        outs = (tmp_path / "a", tmp_path / "b")
        for out in outs:
            out.mkdir()
            runner.execute(load(name), out, video=False)
        return outs

    return go


@pytest.fixture
def recording_run() -> Callable[[Path, int], subprocess.Popen]:
    """Starts ``run-scenario arm-pid --out OUT`` (with its video) in a process in which ``signum`` has its
    default action, and returns the process once its video recorder has started (the partial file exists):
    where a Ctrl-C or a SIGTERM lands mid-run."""

    def start(out: Path, signum: int) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-m", "dezniro.cli", "arm-pid", "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signum, signal.SIG_DFL))
        deadline = time.monotonic() + 120
        while not list(out.glob(".video.partial.mp4")) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert list(out.glob(".video.partial.mp4")), "the recorder never started"
        return proc

    return start


def deterministic_metrics(out: Path) -> dict:
    """metrics.json without the wall-clock keys (``*_wall_s``)."""
    return {k: v for k, v in json.loads((out / "metrics.json").read_text()).items() if not k.endswith("_wall_s")}


# What makes a test slow, as the code that does it reads. Each pattern is matched against the source of the test,
# of its fixtures and of the module-level helpers it calls.
SLOW_BECAUSE = {
    "spawns a process": re.compile(
        r"\bsubprocess\b|\bPopen\b|\bsys\.executable\b|\bEXE\b|\bunshare\b|\bLocalBackend\b|\bRayBackend\b"
        r"|\bray\.init\b|\bos\.fork\b|multiprocessing"),
    "opens a browser or a display": re.compile(r"\bchromium\b|\bbrowser\.|\bXvfb\b|\bxvfb\b|\bscreenshot\b"),
    "runs a whole scenario": re.compile(
        r"\bexecute\(|\brun_twice\b|\bplay_scripted\(|\bsimulate\(|\brun_task\(|\brun_row\(|\bevaluate\("
        r"|\bfingerprint|\bdezniro\.run\("),
    "runs a sweep or a tune": re.compile(r"\brun_sweep\(|\brun_tuning\(|\bsweep_main\(|\btune_main\("),
}


def _source(obj: object) -> str:
    try:
        return textwrap.dedent(inspect.getsource(obj))  # type: ignore[arg-type]
    except (OSError, TypeError):
        return ""


def _called_names(source: str) -> set[str]:
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return set()
    return {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}


def _code_of(item: pytest.Function) -> str:
    """The test's source with its fixtures' and its module's helpers' that it reaches."""
    module = item.module
    seen: set[str] = set()
    parts: list[str] = []
    todo: list[object] = [item.function]
    info = item._fixtureinfo  # noqa: SLF001 - the fixtures a test asks for, transitively (pytest's own record)
    for name in info.names_closure:
        for fixturedef in info.name2fixturedefs.get(name, ()):
            todo.append(fixturedef.func)
    while todo:
        obj = todo.pop()
        key = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', id(obj))}"
        if key in seen:
            continue
        seen.add(key)
        source = _source(obj)
        parts.append(source)
        for name in _called_names(source):
            helper = getattr(module, name, None)
            if inspect.isfunction(helper) and helper.__module__ == module.__name__:
                todo.append(helper)
    params = getattr(item, "callspec", None)
    if params is not None:
        parts.append(repr(params.params))
    return "\n".join(parts)


def slow_reason(item: pytest.Function) -> str | None:
    """Why the rule puts ``item`` in the slow tier, or None for the fast tier."""
    code = _code_of(item)
    for reason, pattern in SLOW_BECAUSE.items():
        if pattern.search(code):
            return reason
    return None


# When the tiers run on every core (``pytest -n auto --dist loadgroup``), two kinds of test stay with the
# other tests of their module, in one worker: those that listen on this machine's ports (a viewer takes the
# first free port from 8080; two at once would each see the other's server where they check that nothing
# listens), and those that use a fixture their module shares (a module's runs, built once, not once a worker).
SERVES_ON_A_PORT = re.compile(r"\bport\b|--view\b|--replay\b|\b[Ss]tudio\b|\blive_view\b|Screen\b|\bopen_screen\b"
                              r"|\bLiveView\b")


def _uses_a_module_fixture(item: pytest.Function) -> bool:
    """True if the test uses a fixture its own module defines to be shared (a module's runs or worlds: those are
    session-scoped, so a worker builds each once however xdist interleaves the modules)."""
    info = item._fixtureinfo  # noqa: SLF001 - pytest's own record of the fixtures a test asks for
    return any(d.scope in ("module", "session") and d.func.__module__ == item.module.__name__
               for name in info.names_closure for d in info.name2fixturedefs.get(name, ()))


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist's own, which reads the groups to schedule by them
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if isinstance(item, pytest.Function):
            reason = slow_reason(item)
            if reason is not None:
                item.add_marker(pytest.mark.slow)
                item.user_properties.append(("slow_because", reason))
            if SERVES_ON_A_PORT.search(_code_of(item)) or _uses_a_module_fixture(item):
                item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def pytest_collection_finish(session: pytest.Session) -> None:
    """Under ``--dist loadgroup`` every grouped test must carry its group in its node id, which is what xdist
    schedules by: pytest 9.2 with xdist 3.8 silently drops it (pytest-xdist#1386), and the tests of a module
    then build their shared runs once a worker and race for the viewer's port. Fail loudly instead."""
    if not getattr(session.config.option, "loadgroup", False):
        return
    lost = [i.nodeid for i in session.items if i.get_closest_marker("xdist_group") and "@" not in i.nodeid]
    if lost:
        raise pytest.UsageError(f"pytest-xdist did not group {len(lost)} tests (first: {lost[0]}); pytest and "
                                "pytest-xdist as pinned in requirements.lock group them")


# What a command imports, run as its console script runs it: the modules of ``HEAVY`` it loaded, one per line.
IMPORTED = """
import sys
from dezniro.commands import run_scenario
sys.argv = ["run-scenario", *sys.argv[1:]]
try:
    run_scenario()
except SystemExit:
    pass
heavy = ("mujoco", "mink", "qpsolvers", "matplotlib", "scipy", "scipy.linalg", "scipy.spatial", "scipy.sparse",
         "scipy.ndimage", "scipy.optimize", "scipy.stats", "ray", "dm_control", "gymnasium", "imageio")
print("\\n".join(m for m in heavy if m in sys.modules), file=sys.stderr)
"""


def imported_by(*args, env=None):
    """The ``HEAVY`` modules ``run-scenario *args`` loaded (in a fresh interpreter, ``env`` its environment),
    and the finished process."""
    proc = subprocess.run([sys.executable, "-c", IMPORTED, *args], capture_output=True, text=True, timeout=300,
                          env=env, check=False)
    return set(proc.stderr.split()), proc
