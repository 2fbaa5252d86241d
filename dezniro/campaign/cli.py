"""``run-sweep`` and ``run-tune``: campaigns of runs on a local pool or a Ray cluster, and automatic tuning.

Exit codes: 0 the sweep ran every run (whatever their verdicts, which are its data), 1 some runs crashed or
raised an error, 2 bad input (nothing started), 130 Ctrl-C (finished runs and their aggregates kept).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dezniro.cli import OneLineParser, load_simulation
from dezniro.interrupts import guarded
from dezniro.errors import DezniroError, InputError


def check_jobs(jobs: int | None) -> None:
    """``--jobs``: 1 or more, or left out for every CPU (the backends take 0 for that)."""
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs {jobs}: expected 1 or more (leave it out for every CPU)")


def sweep_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="run-sweep", description="Run a scenario over a grid of keys and seeds, "
                                "each run in its own folder, with aggregates (sweep.csv, summary.md/.json, plots).")
    p.add_argument("scenario", nargs="?", help="a scenario (name or .toml path) or a campaign from --list")
    p.add_argument("--list", action="store_true", help="list the shipped campaigns and exit")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=[v1,v2,...]",
                   help="a scenario key and its values (TOML), validated as --set is (repeatable: cross product)")
    p.add_argument("--seeds", metavar="A..B", help="seeds A to B, both included, for every grid point")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an override for every run")
    p.add_argument("--metric", help="the metric to summarise and plot against each key (default: the first "
                                    "success criterion's)")
    p.add_argument("--backend", default="local", help="local (a process pool; default) or ray")
    p.add_argument("--address", help="the Ray cluster's address (default: a local Ray started for the sweep)")
    p.add_argument("--jobs", type=int, help="workers (default: every CPU this process may use, or the cluster's)")
    p.add_argument("--out", type=Path, help="output folder (default runs/<name>-sweep-<timestamp>/)")
    p.add_argument("--resume", action="store_true", help="go on with a sweep in --out: skip its complete runs")
    p.add_argument("--force", action="store_true",
                   help="start the sweep in --out again: the previous sweep's files are removed first (a folder "
                        "that holds no run is never cleared)")
    p.add_argument("--video", action="store_true", help="render every run's video (off by default; implies "
                                                        "--outputs full)")
    p.add_argument("--outputs", choices=("lean", "full"), default="lean",
                   help="what each run writes: lean (default) its metrics.json and run.json; full everything "
                        "run-scenario writes (trajectory, model, plots, report: for replay and the report pages)")
    p.add_argument("--quiet", action="store_true", help="no line per finished run")
    return p


def sweep_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``run-sweep``."""
    return guarded("run-sweep", lambda: _sweep_main(argv))


def _sweep_main(argv: Sequence[str] | None) -> int:
    args = sweep_parser().parse_args(argv)
    if not load_simulation("run-sweep"):
        return 2
    from dezniro import runner
    from dezniro.campaign.plan import campaign_files, describe_campaign, make_plan
    from dezniro.campaign.bundle import pack
    from dezniro.campaign.sweep import run_sweep
    from dezniro.workers.backends import make_backend

    if args.list:
        for name, path in campaign_files().items():
            print(f"{name:28s} {describe_campaign(path)}")
        return 0
    if not args.scenario:
        print("run-sweep: error: give a scenario or a campaign (see --list)", file=sys.stderr)
        return 2
    try:
        check_jobs(args.jobs)
        if args.resume and args.out is None:
            raise InputError("--resume needs --out: the folder of the sweep to go on with")
        if args.resume and args.force:
            raise InputError("--resume and --force: go on with the sweep in --out, or start it again, not both")
        if args.resume and not (args.out / "sweep.json").is_file():
            raise InputError(f"--resume: {args.out} holds no sweep (no sweep.json)")
        plan = make_plan(args.scenario, args.grid, args.seeds, args.set, args.metric)
        backend = make_backend(args.backend, args.jobs or 0, args.address)
        if not backend.shares_disk:  # every run's inputs must travel by content: refused here, not mid-sweep
            try:
                for r in plan.runs:
                    pack(plan.base, r.overrides)
            except DezniroError:
                backend.close()
                raise
    except DezniroError as err:
        print(f"run-sweep: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("run-sweep: interrupted before the sweep started", file=sys.stderr)
        return 130
    try:
        out = runner.prepare_out_dir(args.out, args.resume or args.force, f"{plan.name}-sweep", clear=args.force,
                                     taken="pass --resume to go on with the sweep in it, or --force to start again")
        print(f"run-sweep: {len(plan.runs)} runs of {plan.base.stem} on {backend.name} ({backend.workers} "
              f"workers) into {out.path}/", flush=True)
        try:
            say = None if args.quiet else (lambda line: print(line, flush=True))
            result = run_sweep(plan, backend, out.path, resume=args.resume, video=args.video, say=say,
                               outputs=args.outputs)
        finally:
            out.release()
    except DezniroError as err:
        print(f"run-sweep: error: {err}", file=sys.stderr)
        return err.exit_code
    finally:
        backend.close()
    if args.resume:
        print(f"run-sweep: {result.resumed} runs already complete were kept, {len(result.rows) - result.resumed} "
              "run now")
    judged = len(plan.runs) - result.count("interrupted") - (len(plan.runs) - len(result.rows))
    print(f"{plan.name}: {result.count('succeeded')} of {judged} finished runs succeeded "
          f"({result.count('failed')} failed, {result.count('diverged')} diverged, {result.count('crashed')} "
          f"crashed, {result.count('error')} errors); {result.wall_s:.1f} s wall")
    print(f"  results in {out.path}/ (summary.md, sweep.csv, report.html)")
    if result.interrupted:
        print("run-sweep: interrupted; finished runs kept (run-sweep --resume --out ... goes on)", file=sys.stderr)
        return 130
    return 1 if result.count("crashed") or result.count("error") else 0


def tune_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``run-tune`` (see dezniro.campaign.tune)."""
    return guarded("run-tune", lambda: _tune_main(argv))


def _tune_main(argv: Sequence[str] | None) -> int:
    if not load_simulation("run-tune"):
        return 2
    from dezniro import runner
    from dezniro.campaign.tune import make_objective, read_tuning, run_tuning, tuning_files
    from dezniro.workers.backends import make_backend

    p = OneLineParser(prog="run-tune", description="Tune scenario keys with differential evolution, "
                                "each candidate a run in physics; compare the best with the scenario as it is.")
    p.add_argument("scenario", nargs="?", help="a scenario (the baseline), or a tuning from --list")
    p.add_argument("--list", action="store_true", help="list the shipped tunings and exit")
    p.add_argument("--params", help="the keys to tune, comma-separated (a number or an array of numbers each)")
    p.add_argument("--bounds", action="append", default=[], metavar="KEY=LO..HI", help="the search range of a key")
    p.add_argument("--objective", help="the metric to minimise")
    p.add_argument("--constraint", action="append", default=[], metavar="METRIC<=X", help="repeatable")
    p.add_argument("--maxiter", type=int, help="generations (default 20)")
    p.add_argument("--popsize", type=int, help="population per number tuned (default 8)")
    p.add_argument("--seed", type=int, help="the search's random seed (default 0)")
    p.add_argument("--backend", default="local")
    p.add_argument("--address")
    p.add_argument("--jobs", type=int, help="workers (default: every CPU this process may use)")
    p.add_argument("--out", type=Path)
    p.add_argument("--force", action="store_true",
                   help="tune into --out again: the previous tuning's files are removed first (a folder that "
                        "holds no run is never cleared)")
    args = p.parse_args(argv)
    if args.list:
        for name, path in tuning_files().items():
            spec = read_tuning(path)
            print(f"{name:28s} {spec.description} (tunes {', '.join(spec.keys)} of {spec.base})")
        return 0
    try:
        spec = spec_from_args(args)
        check_jobs(args.jobs)
        make_objective(spec)
        backend = make_backend(args.backend, args.jobs or 0, args.address)
    except DezniroError as err:
        print(f"run-tune: error: {err}", file=sys.stderr)
        return err.exit_code
    try:
        out = runner.prepare_out_dir(args.out, args.force, f"{spec.name}-tune", clear=args.force)
        try:
            return run_tuning(spec, backend, out.path)
        finally:
            out.release()
    except DezniroError as err:
        print(f"run-tune: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("run-tune: interrupted; nothing kept but what was written", file=sys.stderr)
        return 130
    finally:
        backend.close()


def spec_from_args(args: argparse.Namespace) -> Any:
    from dezniro.campaign.tune import TuneSpec, parse_bounds, parse_constraint, read_tuning, tuning_files
    from dezniro.errors import ScenarioError

    """A shipped tuning by name (flags override its settings), or one made from the flags."""
    shipped = tuning_files().get(args.scenario or "")
    if shipped is not None:
        spec = read_tuning(shipped)
    else:
        if not args.scenario or not args.params or not args.objective:
            raise ScenarioError("give a tuning from --list, or a scenario with --params, --bounds and --objective")
        keys = tuple(k.strip() for k in args.params.split(",") if k.strip())
        given = dict(parse_bounds(b) for b in args.bounds)
        missing = [k for k in keys if k not in given]
        if missing:
            raise ScenarioError(f"--bounds {missing[0]}=LO..HI: every tuned key needs its search range")
        spec = TuneSpec(name=Path(args.scenario).stem, base=args.scenario, keys=keys,
                        bounds=tuple((given[k],) for k in keys), metric=args.objective,
                        constraints=tuple(parse_constraint(c) for c in args.constraint))
    changes: dict[str, Any] = {}
    for name in ("maxiter", "popsize", "seed"):
        value = getattr(args, name)
        if value is not None:
            if value < (0 if name == "seed" else 1):
                raise ScenarioError(f"--{name} {value}: expected {'0' if name == 'seed' else '1'} or more")
            changes[name] = value
    return TuneSpec(**{**spec.__dict__, **changes})
