"""Training throughput on dm_control cheetah-run at one gradient step per env step: qarl-bench SAC and
QARL (both players), and the peers, Stable-Baselines3's SAC and SBX's (its JAX port), with the same
settings.

    python benchmarks/speed_training.py side_by_side [--quick] [ks=[1,8]] [bf16_ks=[8]] [with_sb3=false]
        [with_sbx=false] [fused_ks=[1,8]]
    python benchmarks/speed_training.py sac  [--quick] [k=8]      # one K alone
    python benchmarks/speed_training.py qarl [--quick] [k=8]

Settings of all (SB3's defaults where it has them): 2 x 256 ReLU networks, Adam 3e-4, batch 256,
tau 0.005, gamma 0.99, one gradient step per env step (``update_every`` 1), initial temperature 1.0
learned toward -dim(A), 1,000 uniform-random warm-up steps before learning starts (SAC), 500-step
episodes, one torch thread. QARL: the adversary phase, then the protagonist phase, 500 steps each per
iteration, each player learning from its 500th transition on; the adversary's temperature comes from
the self-paced curriculum, the protagonist learns its own.

The clock covers only steps at which the learner updates, after learning started: whole
``train_iteration`` calls (everything the agent does) and SB3's or SBX's ``learn`` continued for one
episode. ``side_by_side`` alternates SB3, SBX and qarl-bench SAC at each K in one process, window by
window (``fused_ks``: qarl-bench SAC with ``update: fused`` at those K, in the same rounds). SBX runs
on JAX's CPU backend with one compute thread (``speed_common``); its update is
compiled by XLA once, before the timed windows.
Figures are seed-steps per second: env steps summed over the K seeds.
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed_common import Clock, rates, require_sb3, require_sbx, worker_main  # noqa: E402

TASK, HORIZON = "cheetah-run", 500
SB3_LIKE = dict(hidden=(256, 256), actor_lr=3e-4, critic_lr=3e-4, temperature_lr=3e-4,
                batch_size=256, tau=0.005, update_every=1, gradient_steps=1, learning_starts=1000,
                actor_starts=1000, initial_temperature=1.0, warmup_actions="uniform")


def _context(k: int, iterations: int, episodes: int, horizon: int):
    from qarl_bench.api import AgentContext, Budget
    from qarl_bench.envs import load

    make = partial(load, TASK, horizon=horizon)
    probe = make()
    spec = probe.spec
    probe.close()
    return AgentContext(spec=spec, make_env=make, seeds=list(range(k)),
                        budget=Budget(iterations, episodes, horizon))


def _timed_iterations(agent, warmup: int, measured: int) -> dict:
    """Train ``warmup`` untimed iterations (learning has not started), then time ``measured``."""
    for it in range(warmup):
        agent.train_iteration(it)
    before = agent.counters()[0]
    clock = Clock().start()
    for it in range(warmup, warmup + measured):
        agent.train_iteration(it)
    cpu, wall = clock.read()
    after = agent.counters()[0]
    k = len(agent.counters())
    steps = after["env_steps"] - before["env_steps"]
    updates = after["updates"] - before["updates"]
    return {"env_steps_per_seed": steps, "updates_per_seed": updates, "cpu_s": cpu, "wall_s": wall,
            "seed_steps_per_s": rates(k * steps, cpu, wall),
            "seed_updates_per_s": rates(k * updates, cpu, wall)}


def sac(quick: bool = False, k: int = 1, measured: int | None = None,
        overrides: dict | None = None) -> dict:
    from qarl_bench.builtins.sac import SACAlgorithmParams
    from qarl_bench.builtins.sac.agent import SACAgent

    settings = dict(SB3_LIKE)
    horizon = HORIZON
    if quick:
        horizon = 100
        settings.update(learning_starts=200, actor_starts=200)
    settings.update(overrides or {})
    episodes = settings["learning_starts"] // horizon  # iteration 0 is the warm-up
    measured = measured or (1 if quick or k > 1 else 2)
    agent = SACAgent(SACAlgorithmParams(**settings), _context(k, 1 + measured, episodes, horizon))
    out = _timed_iterations(agent, 1, measured)
    out.update({"algorithm": "sac", "k": k, "task": TASK, "horizon": horizon, "settings": settings})
    return out


def qarl(quick: bool = False, k: int = 1, measured: int | None = None,
         overrides: dict | None = None) -> dict:
    from qarl_bench.builtins.qarl import QARLParams
    from qarl_bench.builtins.qarl.agent import QARLAgent

    settings = dict(SB3_LIKE)
    horizon = 100 if quick else HORIZON
    # one episode per phase; each player has its 500 (quick: 100) transitions after iteration 0
    settings.update(learning_starts=horizon, actor_starts=horizon)
    settings.update(overrides or {})
    measured = measured or (1 if quick or k > 1 else 2)
    agent = QARLAgent(QARLParams(**settings), _context(k, 1 + measured, 1, horizon))
    out = _timed_iterations(agent, 1, measured)
    out.update({"algorithm": "qarl", "k": k, "task": TASK, "horizon": horizon, "settings": settings})
    return out


def _peer_model(peer: str, horizon: int, learning_starts: int):
    """SB3's or SBX's SAC on the task, with the settings above (their ``ent_coef="auto"`` starts the
    temperature at 1.0 and targets -dim(A), as qarl-bench does)."""
    if peer == "sbx":
        require_sb3()
        require_sbx()
        from sbx import SAC

        device = {}
    else:
        require_sb3()
        from stable_baselines3 import SAC

        device = {"device": "cpu"}
    from qarl_bench.envs import load
    from qarl_bench.envs.views import ProtagonistView

    env = ProtagonistView(load(TASK, horizon=horizon))
    return SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000,
               learning_starts=learning_starts, batch_size=256, tau=0.005, gamma=0.99,
               train_freq=1, gradient_steps=1, ent_coef="auto",
               policy_kwargs=dict(net_arch=[256, 256]), seed=0, verbose=0, **device)


def side_by_side(quick: bool = False, ks=(1, 8), with_sb3: bool = True, rounds: int | None = None,
                 overrides: dict | None = None, bf16_ks=(), with_sbx: bool = False,
                 fused_ks=()) -> dict:
    """SB3 SAC, SBX SAC and qarl-bench SAC at each K in one process, in interleaved windows of one episode
    (500 env steps per seed), so that whatever load the machine carries falls on all alike; each
    figure is the median over ``rounds`` windows."""
    import statistics

    from qarl_bench.builtins.sac import SACAlgorithmParams
    from qarl_bench.builtins.sac.agent import SACAgent

    horizon = 100 if quick else HORIZON
    settings = dict(SB3_LIKE)
    if quick:
        settings.update(learning_starts=200, actor_starts=200)
    settings.update(overrides or {})
    warm = -(-settings["learning_starts"] // horizon)  # untimed episodes before learning starts
    rounds = rounds or (1 if quick else 3)
    windows = {}
    for peer in [p for p, wanted in (("sb3", with_sb3), ("sbx", with_sbx)) if wanted]:
        model = _peer_model(peer, horizon, settings["learning_starts"])
        model.learn(warm * horizon + horizon)  # the warm-up, then an episode that compiles SBX's update
        windows[f"{peer} sac"] = (1, lambda model=model: model.learn(horizon, reset_num_timesteps=False))
    runs = ([(k, "fp32", "eager") for k in ks] + [(k, "bf16", "eager") for k in bf16_ks]
            + [(k, "fp32", "fused") for k in fused_ks])
    for k, precision, update in runs:
        params = SACAlgorithmParams(**{**settings, "update": update}, precision=precision)
        agent = SACAgent(params, _context(k, warm + rounds, 1, horizon))
        for it in range(warm):
            agent.train_iteration(it)
        iterations = iter(range(warm, warm + rounds))
        name = (f"sac K={k}" + (" bf16" if precision == "bf16" else "")
                + ("" if update == "eager" else f" {update}"))
        windows[name] = (k, lambda agent=agent, its=iterations: agent.train_iteration(next(its)))
    figures: dict[str, dict[str, list[float]]] = {n: {"cpu": [], "wall": []} for n in windows}
    for _ in range(rounds):
        for name, (k, window) in windows.items():
            clock = Clock().start()
            window()
            cpu, wall = clock.read()
            for key, value in rates(k * horizon, cpu, wall).items():
                figures[name][key].append(value)
    out = {"task": TASK, "horizon": horizon, "rounds": rounds, "settings": settings}
    for name, values in figures.items():
        out[name] = {"seed_steps_per_s": {key: statistics.median(v) for key, v in values.items()},
                     "windows_cpu": values["cpu"]}
    if with_sb3:
        import stable_baselines3
        import torch

        out["stable_baselines3"] = stable_baselines3.__version__
        out["torch_threads"] = torch.get_num_threads()
    if with_sbx:
        import jax
        import sbx

        out["sbx"] = sbx.__version__
        out["jax"] = jax.__version__
    return out


if __name__ == "__main__":
    worker_main({"sac": sac, "qarl": qarl, "side_by_side": side_by_side})
