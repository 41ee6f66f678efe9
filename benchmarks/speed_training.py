"""Training throughput on dm_control cheetah-run at one gradient step per env step: qarl-bench SAC and
QARL (both players), and the peer, Stable-Baselines3's SAC, with the same settings.

    python benchmarks/speed_training.py sac  [--quick] [k=8]
    python benchmarks/speed_training.py qarl [--quick] [k=8]
    python benchmarks/speed_training.py sb3  [--quick]

Settings of all three (SB3's defaults where it has them): 2 x 256 ReLU networks, Adam 3e-4, batch 256,
tau 0.005, gamma 0.99, one gradient step per env step (``update_every`` 1), initial temperature 1.0
learned toward -dim(A), 1,000 uniform-random warm-up steps before learning starts (SAC), 500-step
episodes, one torch thread. QARL: the adversary phase, then the protagonist phase, 500 steps each per
iteration, each player learning from its 500th transition on; the adversary's temperature comes from
the self-paced curriculum, the protagonist learns its own.

The clock covers only steps at which the learner updates: the iterations after learning started
(qarl-bench: whole ``train_iteration`` calls, everything the agent does; SB3: ``learn`` from step
1,000 to its end). Figures are seed-steps per second: env steps summed over the K seeds.
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed_common import Clock, rates, require_sb3, worker_main  # noqa: E402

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
    from qarl_bench.plugins.sac import SACAgent, SACAlgorithmParams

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
    from qarl_bench.plugins.qarl import QARLAgent, QARLParams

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


def sb3(quick: bool = False, measured: int | None = None) -> dict:
    sb3_module = require_sb3()
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from qarl_bench.envs import load
    from qarl_bench.envs.views import ProtagonistView

    horizon = 100 if quick else HORIZON
    learning_starts = 200 if quick else SB3_LIKE["learning_starts"]
    measured = measured or (200 if quick else 2000)
    env = ProtagonistView(load(TASK, horizon=horizon))
    model = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000,
                learning_starts=learning_starts, batch_size=256, tau=0.005, gamma=0.99,
                train_freq=1, gradient_steps=1, ent_coef="auto",
                policy_kwargs=dict(net_arch=[256, 256]), device="cpu", seed=0, verbose=0)

    class StartClock(BaseCallback):
        clock: Clock | None = None

        def _on_step(self) -> bool:
            if self.num_timesteps == learning_starts:
                self.clock = Clock().start()
            return True

    callback = StartClock()
    model.learn(learning_starts + measured, callback=callback)
    cpu, wall = callback.clock.read()
    return {"algorithm": "sb3-sac", "k": 1, "task": TASK, "horizon": horizon,
            "env_steps_per_seed": measured, "cpu_s": cpu, "wall_s": wall,
            "seed_steps_per_s": rates(measured, cpu, wall),
            "stable_baselines3": sb3_module.__version__, "torch_threads": torch.get_num_threads()}


if __name__ == "__main__":
    worker_main({"sac": sac, "qarl": qarl, "sb3": sb3})
