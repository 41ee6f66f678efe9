"""qarl-bench: validate, plan, run and report benchmark suites of robust adversarial RL.

Commands: validate, plan, run, report, plugins, render, verify, schema, new-plugin.

Exit codes: 0 ok; 1 a trial failed (run) or an internal error; 2 bad input or usage; 130 interrupted.
Messages for users are single lines; tracebacks of internal errors go to a log file, never the screen.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import textwrap
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

from qarl_bench.errors import SuiteError, UserError
from qarl_bench.store import RunFolder

if TYPE_CHECKING:
    from qarl_bench.registry import Registry

SUITE = "SUITE is a suite file (YAML), e.g. suites/mujoco.yaml: its environments, algorithms, seeds, " \
        "budget, evaluation and report settings, and named profiles of changes to them."
RUN_DIR = "RUN_DIR is a run folder written by `qarl-bench run` (its results.sqlite holds every " \
          "trial, learning curve and evaluation; manifest.json what ran, on what)."
PROFILE = "a profile from the suite's profiles: block, e.g. quick or paper (default: none, the base " \
          "suite as written, named \"default\")"
EXIT_CODES = {
    "validate": "0 every suite is valid; 2 a problem (each printed as FILE:LINE:COL: message)",
    "plan": "0 ok; 2 a problem in the suite (FILE:LINE:COL: message)",
    "run": "0 every trial done; 1 a trial failed (the others still run); 2 bad input, or a large "
           "plan refused (see --yes); 130 interrupted (resume with the same command)",
    "report": "0 report written; 2 no run store, or a bad --metric/--reference/--formats",
    "plugins": "0 ok",
    "render": "0 videos written; 2 no run store, a bad option, or no OpenGL backend",
    "verify": "0 the digests match; 1 they differ (the first differing iteration is printed); 2 no "
              "run store or no such trial",
    "schema": "0 schema written",
    "new-plugin": "0 package written; 2 a bad name, or the folder exists and is not empty",
}
EXAMPLES = {
    "validate": ["qarl-bench validate suites/mujoco.yaml", "qarl-bench validate suites/*.yaml "
                 "--profile quick"],
    "plan": ["qarl-bench plan suites/mujoco.yaml --profile quick",
             "qarl-bench plan suites/mujoco.yaml --set seeds=10"],
    "run": ["qarl-bench run suites/mujoco.yaml --profile quick",
            "qarl-bench run suites/mujoco.yaml --profile paper --jobs 16 --out runs/paper"],
    "report": ["qarl-bench report runs/mujoco-quick",
               "qarl-bench report runs/a runs/b --out reports/ab --metric mean --formats markdown,csv"],
    "plugins": ["qarl-bench plugins", "QARL_BENCH_PLUGINS=plugins qarl-bench plugins"],
    "render": ["qarl-bench render runs/mujoco-quick", "qarl-bench render runs/mujoco-quick "
               "--kinds nominal,best_response --format mp4"],
    "verify": ["qarl-bench verify runs/mujoco-quick --trial 0123456789ab",
               "qarl-bench verify runs/mujoco-quick --trial 0123456789ab --iterations 3"],
    "schema": ["qarl-bench schema", "qarl-bench schema --out docs/suite.schema.json"],
    "new-plugin": ["qarl-bench new-plugin my-sac", "qarl-bench new-plugin my-task --kind environment --out "
                   "plugins-src/my-task"],
}


WIDTH = 90


def _epilog(command: str) -> str:
    examples = "\n".join(f"  {e}" for e in EXAMPLES[command])
    codes = textwrap.fill(f"exit codes: {EXIT_CODES[command]}", WIDTH, subsequent_indent="  ")
    return f"{codes}\n\nexamples:\n{examples}"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit 2, as for every bad input
        self.print_usage(sys.stderr)
        print(f"qarl-bench: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _command(sub, name: str, summary: str, description: str) -> argparse.ArgumentParser:
    text = textwrap.fill(f"{summary[0].upper()}{summary[1:]}. {description}", WIDTH)
    return sub.add_parser(name, help=summary, description=text, epilog=_epilog(name),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _profile(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", default=None, help=PROFILE)


def _parser() -> argparse.ArgumentParser:
    top = "\n".join(f"  {c}: {e[0]}" for c, e in EXAMPLES.items() if c not in ("plugins", "verify"))
    p = _Parser(prog="qarl-bench", description=__doc__.splitlines()[0].removeprefix("qarl-bench: "),
                epilog=f"exit codes: 0 ok; 1 a trial failed or an internal error; 2 bad input or "
                f"usage; 130 interrupted\n\nexamples:\n{top}\n\n`qarl-bench COMMAND --help` "
                "describes each command.", formatter_class=argparse.RawDescriptionHelpFormatter)
    from qarl_bench.version import __version__

    p.add_argument("--version", action="version", version=f"qarl-bench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    v = _command(sub, "validate", "load and resolve suites; print every error",
                 f"{SUITE} Every problem of every suite and of each of its profiles is printed at "
                 "once, with its place in the file; warnings (a suite that runs, but probably not "
                 "as meant) do not change the exit code.")
    v.add_argument("suites", nargs="+", metavar="SUITE", help="suite files")
    v.add_argument("--profile", default=None, help="only this profile (default: every profile: the "
                   "base suite as written, named \"default\", and each of its profiles: block)")
    _add_set(v)
    pl = _command(sub, "plan", "print the trial table and the estimated cost",
                  f"{SUITE} Prints every trial (its id, environment, algorithm, curriculum, seed and "
                  "estimated env steps and updates) and the totals; trains nothing.")
    pl.add_argument("suite", metavar="SUITE", help="a suite file")
    _profile(pl)
    _add_set(pl)
    pl.add_argument("--jobs", type=_positive, default=None,
                    help="worker processes the wall time is estimated for (default: cores)")
    pl.add_argument("--seed-batch", type=_positive, default=None,
                    help="seeds trained together per process, as for run (default: the suite's)")
    r = _command(sub, "run", "run (or resume) a suite",
                 f"{SUITE} Trains and evaluates every trial into a run folder; run the same command "
                 "again to resume: finished trials are skipped, interrupted ones continue from their "
                 "last checkpoint. A plan estimated above 24 CPU-hours without --profile asks first "
                 "(or needs --yes).")
    r.add_argument("suite", metavar="SUITE", help="a suite file")
    _profile(r)
    _add_set(r)
    r.add_argument("--out", default=None,
                   help="run folder (default runs/<suite>-<profile>, or the folder beside it that "
                   "already holds the same trials)")
    r.add_argument("--jobs", type=_positive, default=None, help="worker processes (default: cores)")
    r.add_argument("--executor", default="local", help="local (default), inline, ray, or a plugin's")
    r.add_argument("--rerun-failed", action="store_true", help="retry trials that failed before")
    r.add_argument("--seed-batch", type=_positive, default=None,
                   help="seeds trained together per process (default: the suite's seed_batch)")
    r.add_argument("--timeout", type=_seconds, default=None, metavar="SECONDS",
                   help="stop a trial group running longer and store it failed (default: the suite's "
                        "budget.timeout, else none)")
    r.add_argument("--max-retries", type=_count_arg, default=2, metavar="N",
                   help="times a group whose worker process died is retried from its checkpoint "
                        "(default 2)")
    r.add_argument("--plain", action="store_true", help="plain progress lines even on a terminal")
    r.add_argument("--live", action="append", default=[], metavar="REPORTER",
                   help="follow the run with a live reporter, e.g. tensorboard (repeatable)")
    r.add_argument("--yes", action="store_true",
                   help="run a large plan without asking (needed when not on a terminal)")
    ray = r.add_argument_group("the ray executor (docs/cluster.md)")
    ray.add_argument("--address", default=None,
                     help="join the Ray cluster at this address (default: $RAY_ADDRESS, else start a "
                          "local one of --jobs CPUs)")
    ray.add_argument("--ray-cpus", type=_positive_float, default=None,
                     help="CPUs per trial group (default: its torch threads)")
    ray.add_argument("--ray-gpus", type=_nonnegative_float, default=None,
                     help="GPUs per trial group (default: 1 when its device is cuda, else 0)")
    ray.add_argument("--ray-memory", type=_size, default=None,
                     help="memory per trial group, e.g. 6GiB (default: the measured estimate)")
    rep = _command(sub, "report", "aggregate run folders into a report",
                   f"{RUN_DIR} Several run folders combine into one report (a trial in two counts "
                   "once). Writes index.html, index.md, results.csv, summary.tex and figures/ as "
                   "the suite's report: block says; the options below override it.")
    rep.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders")
    rep.add_argument("--out", default=None, help="report folder (default reports/<first RUN_DIR's name>)")
    rep.add_argument("--metric", default=None, help="statistic over seeds in the tables, e.g. iqm, "
                     "mean, median (default: the suite's report.metric)")
    rep.add_argument("--reference", default=None, help="algorithm label that scores are normalised "
                     "to and compared with (default: the suite's report.reference)")
    rep.add_argument("--formats", default=None, metavar="LIST", type=_names,
                     help="comma-separated reporters, e.g. markdown,csv (default: the suite's "
                     "report.formats, else every default reporter)")
    plugins = _command(sub, "plugins", "list the registered components",
             "Every algorithm, curriculum, environment, executor, metric and reporter, built in or "
             "from a plugin (entry points, or the folder QARL_BENCH_PLUGINS names).")
    plugins.add_argument("--json", action="store_true", help="machine-readable: one JSON document")
    ren = _command(sub, "render", "film the trained protagonists of a run folder (needs OpenGL)",
                   f"{RUN_DIR} Films each finished trial's final protagonist: nominal and against "
                   "its trained adversary (arrows show the adversary's forces), optionally against "
                   "a freshly trained best-response adversary. Renders offscreen (MUJOCO_GL=egl "
                   "unless you set a backend).")
    ren.add_argument("run_dir", metavar="RUN_DIR", help="a run folder written by `qarl-bench run`")
    ren.add_argument("--trial", action="append", default=[], metavar="ID",
                     help="film only this trial (repeatable; default: every finished trial)")
    ren.add_argument("--episodes", type=_positive, default=1, help="episodes per kind (default 1)")
    ren.add_argument("--kinds", default="nominal,adversary",
                     help="comma-separated: nominal, adversary, best_response (default nominal,adversary)")
    ren.add_argument("--format", choices=("gif", "mp4"), default="gif",
                     help="gif (default) or mp4 (needs the video extra)")
    ren.add_argument("--out", default=None, help="video folder (default RUN_DIR/videos)")
    ver = _command(sub, "verify", "train the start of a stored trial again and compare digests",
                   f"{RUN_DIR} Retrains the first iterations of one trial from its stored "
                   "configuration and compares each iteration's digest (its trajectory and, at "
                   "checkpoints, its state) with the stored one: the same code and machine give "
                   "the same numbers.")
    ver.add_argument("run", metavar="RUN_DIR", help="a run folder written by `qarl-bench run`")
    ver.add_argument("--trial", required=True, metavar="ID")
    ver.add_argument("--iterations", type=_positive, default=1, metavar="N",
                     help="training iterations to repeat (default 1)")
    sc = _command(sub, "schema", "print the JSON Schema of suite files (with every plugin's params)",
                  "Built from the suite models and every registered plugin's params: point an editor's "
                  "YAML support at it for completion and checks as you type.")
    sc.add_argument("--out", default=None, help="write it to this file instead")
    new = _command(sub, "new-plugin", "write a plugin package skeleton whose tests pass",
                   "A package of its own: pyproject.toml with the qarl_bench entry point, the module "
                   "(a working component to change) and conformance tests (qarl_bench.testing).")
    new.add_argument("name", metavar="NAME", help="the component's name, e.g. my-sac")
    new.add_argument("--kind", default="algorithm",
                     choices=("algorithm", "environment", "curriculum", "metric"))
    new.add_argument("--out", default=None, help="folder to create (default ./qarl-bench-NAME)")
    return p


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="override a suite value after the profile, e.g. budget.iterations=20 or "
                        "algorithms[qarl].params.tau=0.01 (repeatable; VALUE is YAML)")


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {value}")
    return value


def _count_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text}")
    return value


def _number(text: str, low: float, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not value >= low or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = _number(text, 0.0, "a positive number")
    if value == 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def _nonnegative_float(text: str) -> float:
    return _number(text, 0.0, "a number >= 0")


_UNITS = {"": 1, "b": 1, "k": 10**3, "kb": 10**3, "kib": 2**10, "m": 10**6, "mb": 10**6,
          "mib": 2**20, "g": 10**9, "gb": 10**9, "gib": 2**30, "t": 10**12, "tb": 10**12, "tib": 2**40}


def _size(text: str) -> int:
    """A memory size: bytes, or a number with a unit (MiB, GiB, MB, GB, ...)."""
    import re

    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)\s*", text)
    unit = match.group(2).lower() if match else None
    if match is None or unit not in _UNITS or float(match.group(1)) <= 0:
        raise argparse.ArgumentTypeError(f"expected a memory size such as 6GiB or 4000MiB, got {text!r}")
    return int(float(match.group(1)) * _UNITS[unit])


RAY_FLAGS = {"address": "address", "ray_cpus": "cpus", "ray_gpus": "gpus", "ray_memory": "memory"}


def cmd_validate(args: argparse.Namespace, registry: Registry) -> int:
    """Without --profile, every profile of every suite: the default's line first, then the others'."""
    from qarl_bench.suite.resolve import resolve_file, validate_file

    problems = []
    for suite in args.suites:
        try:
            if args.profile is None:
                plans = validate_file(suite, registry=registry, overrides=args.overrides)
            else:
                plans = [resolve_file(suite, args.profile, registry=registry, overrides=args.overrides)]
        except SuiteError as exc:
            problems.extend(exc.problems)
            continue
        for warning in dict.fromkeys(w for plan in plans for w in plan.warnings):  # once each
            print(warning, file=sys.stderr)
        first, *others = plans
        more = "".join(f"; {len(p.trials)} in {p.profile}" for p in others)
        print(f"{suite}: ok ({len(first.trials)} trials in profile {first.profile}{more})")
    if problems:
        for problem in problems:
            print(problem, file=sys.stderr)
        return 2
    return 0


def _warn(plan) -> None:
    """A plan's warnings, one located line each, apart from errors: they do not change the exit code."""
    for warning in plan.warnings:
        print(warning, file=sys.stderr)


def _count(n: int) -> str:
    for unit, size in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if n >= size:
            return f"{n / size:.3g}{unit}"
    return str(n)


def cmd_plan(args: argparse.Namespace, registry: Registry) -> int:
    from rich.console import Console
    from rich.table import Table

    from qarl_bench.suite.resolve import resolve_file

    plan = resolve_file(args.suite, args.profile, registry=registry, overrides=args.overrides)
    _warn(plan)
    table = Table(title=f"{plan.suite} / {plan.profile}")
    for col in ("trial", "environment", "algorithm", "curriculum", "seed", "env steps", "updates"):
        table.add_column(col, justify="right" if col in ("seed", "env steps", "updates") else "left")
    for t in plan.trials:
        table.add_row(t.id, t.env_id, t.algorithm_label, t.curriculum_label or "-", str(t.seed),
                      _count(t.estimate.get("env_steps", 0)), _count(t.estimate.get("updates", 0)))
    console = Console(width=max(100, Console().width))
    console.print(table)
    totals = plan.totals()
    groups = len({t.group_key for t in plan.trials})
    print(f"{len(plan.trials)} trials in {groups} configurations; estimated "
          f"{_count(totals['env_steps'])} training env steps, {_count(totals['updates'])} "
          f"gradient updates and {_count(totals['eval_env_steps'])} evaluation env steps")
    _print_cost(plan, args.jobs, args.seed_batch, registry)
    return 0


def _calibration(plan):
    """This host's calibration (measured once, a few seconds, then cached); None with a line why."""
    from qarl_bench.run import cost

    def say(line: str) -> None:
        print(f"qarl-bench: {line}" if "cannot be written" in line else line, file=sys.stderr)

    try:
        return cost.calibration(plan.trials, log=say)
    except UserError as exc:
        print(f"qarl-bench: {exc}; no cost estimate", file=sys.stderr)
        return None


def _print_cost(plan, jobs: int | None, seed_batch: int | None, registry) -> None:
    from qarl_bench.run import cost
    from qarl_bench.run.driver import default_jobs

    cal = _calibration(plan)
    if cal is None:
        return
    jobs = jobs or default_jobs()
    c = cost.estimate(plan, jobs, cal, seed_batch, registry)
    print(f"estimated cost on this host: {cost.hours(c.cpu_s)} CPU-hours; wall time "
          f"{cost.duration(c.wall_s)} with --jobs {jobs} (fp32, each group at its width; "
          f"{cal.load_words()})")


def _confirm(plan, args: argparse.Namespace, cal, registry) -> None:
    """A plan of days, started without --profile (the base suite is usually the full study), runs
    only when confirmed: --yes, or 'y' on a terminal. Its cost is ``plan``'s estimate (``cal``; the
    rough fixed rates when this host has no calibration)."""
    from qarl_bench.run import cost
    from qarl_bench.run.driver import default_jobs
    from qarl_bench.run.guard import CONFIRM_ABOVE_CPU_HOURS, cost_words

    if args.yes or args.profile is not None:
        return
    cal = cal or cost.rough()
    jobs = getattr(args, "jobs", None) or default_jobs()
    estimate = cost.estimate(plan, jobs, cal, getattr(args, "seed_batch", None), registry)
    if estimate.cpu_s / 3600 <= CONFIRM_ABOVE_CPU_HOURS:
        return
    what = (f"{args.suite} without --profile is the base suite: {len(plan.trials)} trials, "
            f"estimated {cost_words(estimate.cpu_s, cal)}")
    if not sys.stdin.isatty():
        raise UserError(f"{what}; not on a terminal to ask: pass --yes to run it, or choose a "
                        "smaller --profile (qarl-bench plan shows each)")
    answer = input(f"{what}. Run it? [y/N] ").strip().lower()
    if answer not in ("y", "yes"):
        raise UserError("not started (pass --yes to skip this question)")


def _run_dir(plan, args: argparse.Namespace) -> Path:
    """--out, else runs/<suite>-<profile>; a folder beside it that holds exactly this study (e.g.
    the base suite when ``paper: {}`` changes nothing) is used instead of training it twice."""
    from qarl_bench.run.guard import siblings

    if args.out:
        out = Path(args.out)
        others = siblings(plan, out)
    else:
        out = Path("runs") / f"{plan.suite}-{plan.profile}"
        others = siblings(plan, out)
        same = [o for o in others if o.same_study]
        if same and not RunFolder(out).store.exists():
            print(f"{same[0].folder} already holds this study: profile {plan.profile} gives the "
                  f"same {len(plan.trials)} trials, evaluated the same way, as profile "
                  f"{same[0].profile}; continuing there (pass --out to use another folder)",
                  file=sys.stderr)
            return same[0].folder
    for other in others:
        print(f"note: {other.folder} (profile {other.profile}) already trained {other.shared} of "
              f"these {len(plan.trials)} trials; {out} trains them again (they are the same trials: "
              f"`qarl-bench report {other.folder} {out}` counts each once)", file=sys.stderr)
    return out


def cmd_run(args: argparse.Namespace, registry: Registry) -> int:
    from qarl_bench.api import RunOptions
    from qarl_bench.run.driver import run_plan
    from qarl_bench.suite.resolve import resolve_file

    options = {key: getattr(args, flag) for flag, key in RAY_FLAGS.items()
               if getattr(args, flag) is not None}
    if options and args.executor != "ray":
        given = ", ".join("--" + flag.replace("_", "-") for flag in RAY_FLAGS
                          if getattr(args, flag) is not None)
        raise UserError(f"{given}: for --executor ray only (this run uses {args.executor!r})")
    plan = resolve_file(args.suite, args.profile, registry=registry, overrides=args.overrides)
    _warn(plan)
    calibration = _calibration(plan)  # one estimate for the guard and the ETA, as plan prints it
    _confirm(plan, args, calibration, registry)
    out = _run_dir(plan, args)
    summary = run_plan(plan, out, RunOptions(
        jobs=args.jobs, executor=args.executor, rerun_failed=args.rerun_failed,
        seed_batch=args.seed_batch, live=False if args.plain else None,
        live_reporters=tuple(args.live), timeout=args.timeout, max_retries=args.max_retries,
        executor_options=options, calibration=calibration), registry=registry)
    print(f"{out}: {_summary_words(summary)}")
    if summary.failed and not summary.interrupted:
        print(f"failed trials keep their tracebacks in {out}/results.sqlite and "
              f"{out}/trials/<id>/log.txt; retry with --rerun-failed", file=sys.stderr)
    return summary.exit_code


def _summary_words(summary) -> str:
    if not summary.executed and not summary.interrupted:
        failed = (f"; {summary.failed} failed before (retry with --rerun-failed)"
                  if summary.failed else "")
        return f"{summary.skipped} already complete, nothing to do{failed}"
    state = "interrupted" if summary.interrupted else "finished"
    return (f"{state}; {summary.executed} trial(s) executed, {summary.done} done, "
            f"{summary.failed} failed, {summary.skipped} already complete")


def cmd_report(args: argparse.Namespace, registry: Registry) -> int:
    from qarl_bench.report import write_report

    runs = [Path(r) for r in args.runs]
    for run in runs:
        if not RunFolder(run).store.exists():
            raise UserError(f"{run}: not a run folder (no {RunFolder.STORE})")
    out = Path(args.out) if args.out else Path("reports") / runs[0].name
    overrides = {k: v for k, v in (("metric", args.metric), ("reference", args.reference),
                                   ("formats", args.formats)) if v is not None}
    written = write_report(runs, out, registry=registry, overrides=overrides)
    for run in runs:  # what produced the numbers travels with them
        manifest = RunFolder(run).manifest
        if manifest.exists():
            name = "manifest.json" if len(runs) == 1 else f"manifest-{run.name}.json"
            shutil.copyfile(manifest, out / name)
    print(f"report written to {out} ({len(written)} files){_open_hint(out, written)}")
    return 0


def _open_hint(out: Path, written) -> str:
    """"; open OUT/index.html" (else index.md) when the report wrote it, else nothing."""
    names = {Path(p).resolve() for p in written}
    for page in ("index.html", "index.md"):
        if (out / page).resolve() in names:
            return f"; open {out / page}"
    return ""


def cmd_plugins(args: argparse.Namespace, registry: Registry) -> int:
    if args.json:
        from qarl_bench.registry import describe

        print(json.dumps(describe(registry), indent=2, sort_keys=False))
        return 0
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title="registered components")
    for col in ("kind", "name", "source", "description"):
        table.add_column(col)
    for entry in registry.entries():
        table.add_row(*(escape(x) for x in (entry.kind, entry.name, entry.source, entry.description)))
    Console(width=max(140, Console().width)).print(table)
    for broken in registry.broken:
        print(f"qarl-bench: {broken}", file=sys.stderr)
    return 0


def cmd_render(args: argparse.Namespace, registry: Registry) -> int:
    from qarl_bench.run.render import render_in_subprocess

    run = Path(args.run_dir)
    if not RunFolder(run).store.exists():
        raise UserError(f"{run}: not a run folder (no {RunFolder.STORE})")
    out = Path(args.out) if args.out else run / "videos"
    videos = render_in_subprocess(run, out, args.trial, args.episodes, args.kinds.split(","),
                                  args.format)
    for v in videos:
        print(f"{out / v['file']}: {v['caption']}")
    print(f"{len(videos)} video(s) written to {out}")
    return 0


def cmd_verify(args: argparse.Namespace, registry: Registry) -> int:
    from qarl_bench.run.verify import verify

    verdict = verify(Path(args.run), args.trial, args.iterations, registry)
    if verdict.ok:
        print(f"match: trial {verdict.trial} reproduces its stored digests for {verdict.iterations} "
              "iteration(s)")
        return 0
    if verdict.mismatch is not None:
        print(f"mismatch: trial {verdict.trial} differs from its stored digest at iteration "
              f"{verdict.mismatch} (of {verdict.iterations} repeated)")
        return 1
    shown = "; ".join(verdict.rows[:5]) + (f"; and {len(verdict.rows) - 5} more"
                                           if len(verdict.rows) > 5 else "")
    print(f"mismatch: trial {verdict.trial} reproduces its digests for {verdict.iterations} "
          f"iteration(s), but {len(verdict.rows)} stored curve row(s) differ from them: {shown}")
    return 1



def cmd_schema(args: argparse.Namespace, registry: Registry) -> int:
    from qarl_bench.suite.jsonschema import render

    text = render(registry)
    if args.out:
        Path(args.out).write_text(text)
        print(f"schema written to {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_new_plugin(args: argparse.Namespace, registry: Registry | None) -> int:
    from qarl_bench.scaffold import write_package

    folder = write_package(args.name, args.kind, Path(args.out) if args.out else None)
    print(f"{args.kind} plugin {args.name!r} written to {folder}; next: pip install -e {folder} "
          f"&& pytest {folder}")
    return 0


def _warn_broken(registry: Registry) -> None:
    """Every command that loads the plugins says which were skipped (one line each)."""
    for broken in registry.broken:
        print(f"qarl-bench: warning: {broken}", file=sys.stderr)


COMMANDS = {"validate": cmd_validate, "plan": cmd_plan, "run": cmd_run, "report": cmd_report,
            "plugins": cmd_plugins, "render": cmd_render, "verify": cmd_verify, "schema": cmd_schema,
            "new-plugin": cmd_new_plugin}
WARN_BROKEN = ("validate", "plan", "run", "report", "render", "verify", "schema")
NO_REGISTRY = ("new-plugin",)  # writes files from templates: no plugin is loaded


def _log_path() -> Path:
    base = Path(os.environ.get("QARL_BENCH_LOG_DIR", tempfile.gettempdir()))
    return base / "qarl-bench-error.log"


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "disable")
    logging.getLogger("absl").setLevel(logging.ERROR)
    args = _parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)  # `kill` stops as cleanly as Ctrl-C
    # A shell starts background jobs with SIGINT ignored, and Python then keeps it ignored: a run
    # started with `&` or nohup must still stop cleanly on `kill -INT`.
    previous_int = signal.signal(signal.SIGINT, _terminate)
    try:
        # The one registry of this process: every command's path is handed it, none builds another.
        from qarl_bench.registry import build_registry

        registry = None if args.command in NO_REGISTRY else build_registry()
        if args.command in WARN_BROKEN:
            _warn_broken(registry)
        return COMMANDS[args.command](args, registry)
    except SuiteError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return 2
    except UserError as exc:
        print(f"qarl-bench: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("qarl-bench: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        path = _log_path()
        path.write_text(traceback.format_exc())
        print(f"qarl-bench: internal error: {type(exc).__name__}: {exc} (traceback in {path})",
              file=sys.stderr)
        return 1
    finally:
        if argv is not None:  # called in a process that goes on: its handlers back
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
        # else the command line's process ends now; a Ctrl-C after the first stays ignored


def _terminate(signum, frame) -> None:
    """The first Ctrl-C (or SIGTERM) stops the command; further ones while it stops its workers and
    stores what it has are ignored, so that it still ends with exit 130 and nothing half done."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
