"""The framework's own overhead: a trial through ``qarl-bench run`` against the same agent trained
directly, and the cost of QARL's curriculum updates.

    python benchmarks/speed_overhead.py framework [--quick]     # runs the two below, side by side
    python benchmarks/speed_overhead.py direct suite="..." iterations=N
    python benchmarks/speed_overhead.py cli suite="..."
    python benchmarks/speed_overhead.py curriculum [--quick]

``framework`` writes a one-trial suite (QARL at the paper's settings on cartpole-swingup, one seed,
learning from 500 transitions on so that every iteration is a learning one, checkpoints every
iteration, learning-curve episodes as usual, no final evaluation) and starts two processes at once,
one per core: ``cli`` runs it with ``qarl-bench run`` (default executor: a worker process; the driver
plans, writes the store, follows progress); ``direct`` builds the same agent from the same plan
(``runner.build_agent``) and runs the same loop of training iterations and learning-curve episodes,
nothing else. Overhead = extra CPU time of the ``qarl-bench run`` process tree over the direct
process (interpreter and imports included in both). It is measured for a trial of 1 iteration and
one of N; the difference separates the fixed cost (the driver's imports and planning, starting a
worker) from the cost per iteration (store writes, progress, checkpoints), and the two give the
share in a trial of the paper's 200 iterations of that size.

``curriculum``: SelfPacedGamma at the paper's settings (M = 30 pairs, 10 episodes per iteration, so
an update every third iteration), returns above the threshold so that every update solves its
constrained problem; mean time per iteration and the longest update.
"""

from __future__ import annotations

import json
import os
import resource
import sqlite3
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed_common import Clock, parse_result, worker_main  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TASK = "cartpole-swingup"


def suite_text(iterations: int, episodes: int) -> str:
    return textwrap.dedent(f"""\
        name: overhead
        seeds: 1
        budget: {{iterations: {iterations}, episodes_per_phase: {episodes}, horizon: 500,
                  checkpoint_every: 1}}
        environments: [{TASK}]
        algorithms:
          - {{name: qarl, curriculum: {{name: self-paced-gamma, xi: 10}},
             params: {{learning_starts: 500, actor_starts: 500}}}}
        evaluation: {{nominal: false, adversary: false, sweeps: false, grid: false, curve_episodes: 2}}
        """)


def direct(quick: bool = False, suite: str = "", iterations: int = 1) -> dict:
    import numpy as np

    from qarl_bench.registry import build_registry
    from qarl_bench.run.rollout import run_episodes
    from qarl_bench.run.worker import build_agent
    from qarl_bench.suite.resolve import resolve_file

    total = Clock().start()
    trials = list(resolve_file(suite).trials)
    agent, make_env, _ = build_agent(trials, registry=build_registry())
    curve_envs = [make_env() for _ in trials]
    loop = Clock().start()
    for it in range(iterations):
        agent.train_iteration(it)
        seeds = np.tile(np.random.default_rng([10**6, it]).integers(0, 2**31, 2), (len(trials), 1))
        protagonist = agent.protagonist()
        run_episodes(curve_envs, protagonist, None, seeds, True)
        run_episodes(curve_envs, protagonist, agent.curve_adversary(), seeds, True)
    loop_cpu, loop_wall = loop.read()
    _, wall = total.read()
    usage = resource.getrusage(resource.RUSAGE_SELF)  # the whole process: interpreter, imports too
    return {"loop_cpu_s": loop_cpu, "loop_wall_s": loop_wall,
            "process_cpu_s": usage.ru_utime + usage.ru_stime, "process_wall_s": wall}


def cli(quick: bool = False, suite: str = "") -> dict:
    out = Path(tempfile.mkdtemp(prefix="qarl-bench-overhead-"))
    code = "import sys; from qarl_bench.cli import main; sys.exit(main(sys.argv[1:]))"
    clock = Clock().start()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, "-c", code, "run", suite, "--jobs", "1", "--plain",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    _, wall = clock.read()
    if done.returncode != 0:
        raise RuntimeError(f"qarl-bench run failed:\n{done.stdout}\n{done.stderr}")
    with sqlite3.connect(out / "results.sqlite") as db:
        trial_wall, started, finished, status = db.execute(
            "SELECT wall_s, started, finished, status FROM trials").fetchone()
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"process_cpu_s": cpu, "process_wall_s": wall, "trial_loop_wall_s": trial_wall,
            "trial_wall_s": finished - started, "status": status, "out": str(out)}


def _side_by_side(suite: Path, iterations: int) -> dict:
    """``cli`` and ``direct`` on the same suite at once, one process per core."""
    script = str(Path(__file__).resolve())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    commands = {
        "direct": [sys.executable, script, "direct", f"suite={json.dumps(str(suite))}",
                   f"iterations={iterations}"],
        "cli": [sys.executable, script, "cli", f"suite={json.dumps(str(suite))}"],
    }
    started = {name: subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True)
               for name, command in commands.items()}
    results = {}
    for name, proc in started.items():
        stdout, stderr = proc.communicate()
        result = parse_result(stdout)
        if proc.returncode != 0 or result is None:
            raise RuntimeError(f"{name} failed ({proc.returncode}):\n{stdout}\n{stderr[-3000:]}")
        results[name] = result
    results["overhead_cpu_s"] = results["cli"]["process_cpu_s"] - results["direct"]["process_cpu_s"]
    return results


def framework(quick: bool = False, iterations: int | None = None, episodes: int | None = None,
              paper_iterations: int = 200) -> dict:
    """Two trial lengths (1 and ``iterations``) separate the fixed cost from the per-iteration one
    (quick: one trial of one iteration, no separation)."""
    iterations = iterations or (1 if quick else 3)
    episodes = episodes or (1 if quick else 3)
    folder = Path(tempfile.mkdtemp(prefix="qarl-bench-overhead-"))
    runs = {}
    for n in sorted({1, iterations}):
        suite = folder / f"overhead-{n}.yaml"
        suite.write_text(suite_text(n, episodes))
        runs[n] = _side_by_side(suite, n)
    long = runs[iterations]
    fixed = per_iteration = paper_share = iteration_cpu = None
    if iterations > 1:
        per_iteration = (long["overhead_cpu_s"] - runs[1]["overhead_cpu_s"]) / (iterations - 1)
        fixed = runs[1]["overhead_cpu_s"] - per_iteration
        iteration_cpu = long["direct"]["loop_cpu_s"] / iterations
        # a trial of the paper's length at this iteration size: the fixed cost is spread over it
        paper_share = (fixed + paper_iterations * per_iteration) / (
            fixed + paper_iterations * (iteration_cpu + per_iteration))
    return {
        "iterations": iterations, "episodes_per_phase": episodes, "task": TASK,
        "runs": {str(n): r for n, r in runs.items()},
        "direct": long["direct"], "cli": long["cli"],
        "overhead_cpu_s": long["overhead_cpu_s"],
        "overhead_share": long["overhead_cpu_s"] / long["cli"]["process_cpu_s"],
        "fixed_cpu_s": fixed, "per_iteration_cpu_s": per_iteration,
        "per_iteration_share": None if per_iteration is None else per_iteration / iteration_cpu,
        "paper_length_share": paper_share, "paper_iterations": paper_iterations,
        # the loop alone by wall time: the trial's loop as the store records it against the direct one
        "loop_overhead_share": 1 - long["direct"]["loop_wall_s"] / long["cli"]["trial_loop_wall_s"],
    }


def curriculum(quick: bool = False, iterations: int | None = None) -> dict:
    import numpy as np

    from qarl_bench.api import CurriculumContext
    from qarl_bench.builtins.curricula import SelfPacedGamma, SelfPacedGammaParams

    iterations = iterations or (9 if quick else 60)
    teacher = SelfPacedGamma(SelfPacedGammaParams(), CurriculumContext(200, 5, 0.99, 500))
    rng = np.random.default_rng(0)
    times = []
    for it in range(iterations):
        values = teacher.sample(10, rng)
        returns = rng.uniform(40, 60, 10)  # above xi = 10: every update solves its problem
        start = time.perf_counter()
        teacher.observe(values, returns)
        teacher.end_iteration(it)
        times.append(time.perf_counter() - start)
    updates = [t for i, t in enumerate(times) if (i + 1) % 3 == 0]
    return {"iterations": iterations, "mean_s_per_iteration": float(np.mean(times)),
            "max_update_s": float(np.max(updates)), "mean_update_s": float(np.mean(updates)),
            "accepted": teacher.accepted, "final_shape": float(teacher.shape)}


if __name__ == "__main__":
    worker_main({"framework": framework, "direct": direct, "cli": cli, "curriculum": curriculum})
