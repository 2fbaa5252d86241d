"""``run-tune``: automatic tuning of scenario keys with scipy's differential evolution, every candidate a run in
physics on the sweep backends (``workers=`` takes the backend's map), against an objective metric under
constraints on other metrics; then the best and the scenario as it stands (the baseline) are run into their
own folders and compared.

Constraints are a penalty that ranks every infeasible candidate behind every feasible one, and infeasible
ones by how far they are outside (a metric not measured counts as far outside): one run per candidate, no
separate constraint evaluations.
"""

from __future__ import annotations

import math
import re
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dezniro import plots, runner, tasks
from dezniro.campaign.plan import toml_value
from dezniro.errors import ScenarioError
from dezniro.io import write_json_atomic, write_text_atomic
from dezniro.paths import SCENARIOS_DIR
from dezniro.report import write_index, write_report
from dezniro.report.html import fmt_value
from dezniro.scenario.files import find
from dezniro.workers.backends import Backend

TUNINGS_DIR = SCENARIOS_DIR / "tuning"
INFEASIBLE = 1e9  # added to a candidate outside the constraints (any feasible candidate scores below it)
_CONSTRAINT = re.compile(r"^\s*([A-Za-z0-9_]+)\s*(<=|>=)\s*([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class Constraint:
    """``metric <= bound`` or ``metric >= bound``."""

    metric: str
    op: str
    bound: float

    def violation(self, value: Any) -> float:
        """0 when met; how far outside otherwise (relative to the bound's size); 1e3 when not measured."""
        if value is None or isinstance(value, bool) or not math.isfinite(float(value)):
            return 1e3
        over = float(value) - self.bound if self.op == "<=" else self.bound - float(value)
        return max(0.0, over) / max(1.0, abs(self.bound))

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.bound:g}"


def parse_constraint(text: str) -> Constraint:
    match = _CONSTRAINT.match(text)
    if match is None:
        raise ScenarioError(f"--constraint {text!r}: expected METRIC<=X or METRIC>=X")
    return Constraint(match.group(1), match.group(2), float(match.group(3)))


@dataclass(frozen=True)
class Objective:
    """The function differential evolution minimises: x → a run of the base scenario with the keys set from x
    → its objective metric (plus the penalty). Picklable, so it runs on any backend's workers."""

    base: str
    keys: tuple[str, ...]
    sizes: tuple[int, ...]  # 0 for a scalar key, n for an array of n numbers
    metric: str
    constraints: tuple[Constraint, ...]

    def overrides(self, x: Sequence[float]) -> list[str]:
        out, i = [], 0
        for key, size in zip(self.keys, self.sizes):
            if size == 0:
                out.append(f"{key}={toml_value(float(x[i]))}")
                i += 1
            else:
                out.append(f"{key}={toml_value([float(v) for v in x[i:i + size]])}")
                i += size
        return out

    def metrics(self, x: Sequence[float]) -> dict[str, Any]:
        return runner.evaluate(tasks.load(self.base, self.overrides(x)))

    def score(self, metrics: dict[str, Any]) -> float:
        value = metrics.get(self.metric)
        violation = sum(c.violation(metrics.get(c.metric)) for c in self.constraints)
        if value is None or not math.isfinite(float(value)):
            return INFEASIBLE * (2.0 + violation)
        return float(value) + (INFEASIBLE * (1.0 + violation) if violation > 0 else 0.0)

    def __call__(self, x: Sequence[float]) -> float:
        return self.score(self.metrics(x))


@dataclass(frozen=True)
class TuneSpec:
    """A tuning: the base scenario, the keys and their bounds, the objective, constraints, search settings."""

    name: str
    base: str
    keys: tuple[str, ...]
    bounds: tuple[tuple[tuple[float, float], ...], ...]  # per key: one (lo, hi), or one per element of an array
    metric: str
    constraints: tuple[Constraint, ...]
    maxiter: int = 20
    popsize: int = 8
    seed: int = 0
    description: str = ""


def key_size(base: str, key: str) -> int:
    """0 if the scenario's value at ``key`` is a number, n if it is an array of n numbers."""
    data: Any = tomllib.loads(find(base).read_text(encoding="utf-8"))
    for part in key.split("."):
        data = data[int(part)] if isinstance(data, list) else data.get(part) if isinstance(data, dict) else None
        if data is None:
            raise ScenarioError(f"--params {key}: the scenario {base} has no such key to tune")
    if isinstance(data, (int, float)) and not isinstance(data, bool):
        return 0
    if isinstance(data, list) and data and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in data):
        return len(data)
    raise ScenarioError(f"--params {key}: expected a number or an array of numbers to tune, got {data!r}")


def make_objective(spec: TuneSpec) -> tuple[Objective, list[tuple[float, float]]]:
    """The objective and DE's bounds (one pair per number), validated: the base with the bounds' corners loads,
    and the objective and constraints are metrics of its task."""
    sizes = tuple(key_size(spec.base, k) for k in spec.keys)
    objective = Objective(spec.base, spec.keys, sizes, spec.metric, spec.constraints)
    bounds: list[tuple[float, float]] = []
    for key, pairs, size in zip(spec.keys, spec.bounds, sizes):
        if len(pairs) not in (1, max(1, size)):
            raise ScenarioError(f"bounds of {key}: {len(pairs)} ranges for {max(1, size)} numbers; give one range, "
                                "or one per element")
        for lo, hi in pairs:
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ScenarioError(f"bounds of {key}: expected LO < HI, got [{lo:g}, {hi:g}]")
        bounds += list(pairs) * max(1, size) if len(pairs) == 1 else list(pairs)
    scenario = tasks.load(spec.base, objective.overrides([lo for lo, _ in bounds]))
    tasks.load(spec.base, objective.overrides([hi for _, hi in bounds]))
    task = tasks.task_of(scenario)
    for metric in [spec.metric, *(c.metric for c in spec.constraints)]:
        if not task.reports(metric):
            raise ScenarioError(f"metric {metric!r}: not a metric of {spec.base} (task '{scenario.common.task}')")
    return objective, bounds


def parse_bounds(text: str) -> tuple[str, tuple[float, float]]:
    key, sep, rng = text.partition("=")
    lo, dots, hi = rng.partition("..")
    try:
        pair = (float(lo), float(hi))
    except ValueError:
        pair = (math.nan, math.nan)
    if not sep or not dots or not all(math.isfinite(v) for v in pair) or pair[0] >= pair[1]:
        raise ScenarioError(f"--bounds {text!r}: expected KEY=LO..HI with LO < HI")
    return key.strip(), pair


def tuning_files() -> dict[str, Path]:
    return {p.stem: p for p in sorted(TUNINGS_DIR.glob("*.toml"))}


_SPEC_KEYS = {"description", "base", "params", "bounds", "objective", "constraints", "maxiter", "popsize", "seed"}


def read_tuning(path: Path) -> TuneSpec:
    """A shipped tuning file (``scenarios/tuning/*.toml``)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ScenarioError(f"{path}: cannot read: {err}") from None
    unknown = sorted(set(data) - _SPEC_KEYS)
    if unknown:
        raise ScenarioError(f"{path}: key '{unknown[0]}': unknown; valid keys: {', '.join(sorted(_SPEC_KEYS))}")
    try:
        keys = tuple(data["params"])
        bounds = tuple(_ranges(data["bounds"][k], f"{path}: key 'bounds.{k}'") for k in keys)
        return TuneSpec(name=path.stem, base=data["base"], keys=keys, bounds=bounds,
                        metric=data["objective"],
                        constraints=tuple(parse_constraint(c) for c in data.get("constraints", [])),
                        maxiter=int(data.get("maxiter", 20)), popsize=int(data.get("popsize", 8)),
                        seed=int(data.get("seed", 0)), description=data.get("description", ""))
    except KeyError as err:
        raise ScenarioError(f"{path}: key {err}: missing (base, params, bounds for each param, objective)") \
            from None


def _ranges(value: Any, where: str) -> tuple[tuple[float, float], ...]:
    """``[lo, hi]`` or ``[[lo, hi], ...]`` (one per element) as pairs of floats."""
    try:
        if value and all(isinstance(v, (int, float)) for v in value):
            return ((float(value[0]), float(value[1])),) if len(value) == 2 else _bad(where)
        return tuple((float(lo), float(hi)) for lo, hi in value)
    except (TypeError, ValueError):
        return _bad(where)


def _bad(where: str) -> Any:
    raise ScenarioError(f"{where}: expected [LO, HI] or one [LO, HI] per element")


@dataclass
class TuneResult:
    best_x: list[float]
    best_overrides: list[str]
    best_score: float
    feasible: bool
    evaluations: int
    generations: list[dict[str, Any]]
    wall_s: float


def tune(spec: TuneSpec, backend: Backend, say: Any = None) -> TuneResult:
    """Differential evolution over the spec's keys, the population evaluated on ``backend``."""
    objective, bounds = make_objective(spec)
    generations: list[dict[str, Any]] = []
    start = time.perf_counter()

    def callback(intermediate_result: Any) -> None:  # scipy passes the OptimizeResult to a parameter so named
        best = float(intermediate_result.fun)
        generations.append({"generation": len(generations) + 1, "best": best,
                            "x": [float(v) for v in intermediate_result.x], "wall_s": time.perf_counter() - start})
        if say is not None:
            shown = f"infeasible (violation {best / INFEASIBLE - 1:.3g})" if best >= INFEASIBLE else f"{best:.6g}"
            say(f"run-tune: generation {len(generations)}: best {spec.metric} {shown}")

    from scipy.optimize import differential_evolution  # the tuner's alone

    result = differential_evolution(objective, bounds, maxiter=spec.maxiter, popsize=spec.popsize, seed=spec.seed,
                                    workers=backend, updating="deferred", polish=False, callback=callback,
                                    tol=0.0, atol=0.0)  # every generation runs: an all-infeasible start
                                                        # looks converged to scipy's relative test
    return TuneResult(best_x=[float(v) for v in result.x], best_overrides=objective.overrides(result.x),
                      best_score=float(result.fun), feasible=bool(result.fun < INFEASIBLE),
                      evaluations=int(result.nfev), generations=generations, wall_s=time.perf_counter() - start)


COMPARED = ("itae_rad_s2", "overshoot_pct", "settling_time_s")


def comparison(spec: TuneSpec, best: dict[str, Any], baseline: dict[str, Any]) -> str:
    """``tune.md``: the tuned keys and every shared numeric metric of interest, baseline beside best."""
    lines = [f"# {spec.name}: {spec.description}", "",
             f"Objective: minimise `{spec.metric}`; constraints: "
             + (", ".join(f"`{c}`" for c in spec.constraints) or "none") + ".", "",
             "| metric | baseline (the scenario as shipped) | tuned | tuned / baseline |", "|---|---|---|---|"]
    names = [spec.metric, *(c.metric for c in spec.constraints)]
    names += sorted(k for k in best if any(k.endswith(m) for m in COMPARED) and k not in names)
    for name in names:
        b, t = baseline.get(name), best.get(name)
        ratio = (f"{t / b:.3g}" if isinstance(t, (int, float)) and isinstance(b, (int, float)) and b
                 and not isinstance(b, bool) else "")
        lines.append(f"| `{name}` | {fmt_value(b)} | {fmt_value(t)} | {ratio} |")
    for c in spec.constraints:
        for label, m in (("baseline", baseline), ("tuned", best)):
            if c.violation(m.get(c.metric)) > 0:
                lines.append(f"\n**The {label} breaks `{c}`** ({c.metric} = {fmt_value(m.get(c.metric))}).")
    return "\n".join(lines) + "\n"


def run_tuning(spec: TuneSpec, backend: Backend, out_dir: Path) -> int:
    """Search, then run the best and the baseline into ``best/`` and ``baseline/``, and write the comparison."""
    print(f"run-tune: tuning {', '.join(spec.keys)} of {spec.base} for {spec.metric} on {backend.name} "
          f"({backend.workers} workers) into {out_dir}/", flush=True)
    result = tune(spec, backend, say=lambda line: print(line, flush=True))
    reports = {}
    for label, overrides in (("best", result.best_overrides), ("baseline", [])):
        folder = out_dir / label
        folder.mkdir(exist_ok=True)
        reports[label] = runner.execute(tasks.load(spec.base, overrides), folder, video=False, index=False)
    best, baseline = reports["best"].metrics, reports["baseline"].metrics
    write_text_atomic(out_dir / "tune.md", comparison(spec, best, baseline))
    plots.plot_convergence(result.generations, spec.metric, INFEASIBLE, out_dir)
    b_value, t_value = baseline.get(spec.metric), best.get(spec.metric)
    ratio = (float(t_value) / float(b_value) if isinstance(t_value, (int, float)) and isinstance(b_value, (int, float))
             and b_value else None)
    write_json_atomic(out_dir / "tune.json", {
        "name": spec.name, "base": spec.base, "keys": list(spec.keys),
        "bounds": [[list(p) for p in b] for b in spec.bounds],
        "objective": spec.metric, "constraints": [str(c) for c in spec.constraints],
        "maxiter": spec.maxiter, "popsize": spec.popsize, "seed": spec.seed,
        "best_x": result.best_x, "best_overrides": result.best_overrides, "feasible": result.feasible,
        "evaluations": result.evaluations, "generations": result.generations, "wall_s": result.wall_s,
        "objective_ratio_to_baseline": ratio})
    metrics = {"scenario": spec.name, "task": "tune", "seed": spec.seed, "evaluations": result.evaluations,
               "feasible": result.feasible, f"best_{spec.metric}": best.get(spec.metric),
               f"baseline_{spec.metric}": baseline.get(spec.metric), "objective_ratio_to_baseline": ratio,
               "success": result.feasible}
    if not result.feasible:
        metrics["reason"] = "no candidate met every constraint: widen the bounds or give more generations"
    write_json_atomic(out_dir / "metrics.json", metrics)
    write_json_atomic(out_dir / "run.json", {
        "scenario": spec.name, "description": f"Tuning of {spec.base}: {spec.description}",
        "scenario_file": str(find(spec.base)), "overrides": result.best_overrides, "criteria": [],
        "wall_time_s": result.wall_s, "sim_time_s": 0.0, "versions": runner.versions(), "expected_success": True})
    write_index(out_dir)
    write_report(out_dir)
    write_index(out_dir.parent)
    print(f"{spec.name}: best {', '.join(result.best_overrides)}")
    if ratio is not None:
        print(f"  {spec.metric}: {t_value:.4g} (baseline {b_value:.4g}, ratio {ratio:.3f}); "
              f"{'every constraint met' if result.feasible else 'constraints NOT met'}; {result.evaluations} runs "
              f"in {result.wall_s:.0f} s")
    print(f"  results in {out_dir}/ (tune.md, tune.json, best/, baseline/)")
    return 0 if result.feasible else 1
