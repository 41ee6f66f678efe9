"""The project's SAC update alone (no environment): seed-updates per second (gradient steps summed
over the K seeds of one batched update).

    python benchmarks/speed_bare.py bare [--quick] [ks=[1,4,8]] [hidden=[256,256]] [precision="fp32"]
        [updates='["eager","fused"]']

One player with the dimensions of cheetah-run (17 observations, 6 actions), batch 256, a replay buffer
of 10,000 random transitions, learned temperature: exactly ``SAC.update`` with its critic, actor and
temperature steps. The K values are timed in interleaved rounds (round-robin windows in one process),
so that a neighbour's load falls on all of them alike; each figure is the median over its windows.

Share of peak: the FLOPs of one update are counted by ``torch.utils.flop_counter.FlopCounterMode``
(2 m n k per matrix product that the update runs, backward included, weight gradients skipped where
the update skips them; the width-one output layers and all elementwise work count nothing), and the
core's peak is the best rate of a one-thread fp32 square matmul of size 256 to 2048 measured in the
same process (``matmul_peak``).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed_common import Clock, worker_main  # noqa: E402

OBS_DIM, ACT_DIM = 17, 6  # dm_control cheetah-run


def make_player(k: int, hidden, precision: str = "fp32", obs_dim: int = OBS_DIM,
                act_dim: int = ACT_DIM, batch_size: int = 256, update: str = "eager",
                device: str = "cpu"):
    import torch

    from qarl_bench.sac.learner import SAC, SACParams

    params = SACParams(hidden=tuple(hidden), batch_size=batch_size, learning_starts=1,
                       actor_starts=1, update="fused" if update == "compiled" else update)
    player = SAC(params, obs_dim=obs_dim, act_dim=act_dim, seeds=list(range(k)),
                 role="protagonist", gamma=0.99, capacity=10_000, precision=precision,
                 device=device)
    if update == "compiled":  # the fused step compiled whole: timed, not a suite option
        from qarl_bench.sac.fused import FusedUpdate

        player._fused = FusedUpdate(player, compiled=True)
    generator = torch.Generator().manual_seed(0)
    if player.device.type == "cpu":
        player.buffer.data.normal_(generator=generator)
    else:  # the same numbers, drawn on the host
        player.buffer.data.copy_(torch.randn(player.buffer.data.shape, generator=generator))
    player.buffer.data[..., obs_dim:obs_dim + act_dim].clamp_(-1, 1)
    player.buffer.size = player.buffer.capacity
    for _ in range(3):  # first calls allocate optimiser state
        player.update()
    return player


def update_flops(player) -> int:
    """Matrix-product FLOPs of one ``player.update()`` (forward and backward)."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        player.update()
    return counter.get_total_flops()


def matmul_peak(window: float = 1.0, sizes=(256, 512, 1024, 2048)) -> dict:
    """One thread's fp32 matmul rate, GFLOP per CPU-second, by square size; ``best`` is the peak."""
    import torch

    rates = {}
    for n in sizes:
        a, b = torch.randn(n, n), torch.randn(n, n)
        out = torch.empty(n, n)
        torch.mm(a, b, out=out)
        clock, count = Clock().start(), 0
        while clock.read()[0] < window:
            torch.mm(a, b, out=out)
            count += 1
        rates[str(n)] = 2 * n**3 * count / clock.read()[0] / 1e9
    return {"gflop_per_s": rates, "best": max(rates.values())}


def bare(quick: bool = False, ks=(1, 4, 8), hidden=(256, 256), precision: str = "fp32",
         rounds: int | None = None, window: float | None = None, batch_size: int = 256,
         updates=("eager",)) -> dict:
    """``updates``: the update paths timed (``eager``, ``fused``); every (path, K) pair takes its
    window in the same rounds, so their ratios see the same load. The eager figures keep their
    place (``seed_updates_per_s``); the others go to ``by_update[path]``."""
    rounds = rounds or (2 if quick else 5)
    window = window or (0.3 if quick else 1.0)
    players = {(u, k): make_player(k, hidden, precision, batch_size=batch_size, update=u)
               for k in ks for u in updates}
    flops = {k: update_flops(players[(updates[0], k)]) for k in ks}
    peak = matmul_peak(min(window, 1.0))
    cpu_rates: dict[tuple, list[float]] = {key: [] for key in players}
    wall_rates: dict[tuple, list[float]] = {key: [] for key in players}
    for _ in range(rounds):
        for (u, k), player in players.items():
            clock, n = Clock().start(), 0
            while clock.read()[0] < window:
                player.update()
                n += 1
            cpu, wall = clock.read()
            cpu_rates[(u, k)].append(n * k / cpu)
            wall_rates[(u, k)].append(n * k / wall)
    by_update = {
        u: {str(k): {"cpu": statistics.median(cpu_rates[(u, k)]),
                     "wall": statistics.median(wall_rates[(u, k)]),
                     "cpu_best": max(cpu_rates[(u, k)]),
                     "share_of_peak": flops[k] * statistics.median(cpu_rates[(u, k)]) / k / 1e9
                     / peak["best"]}
            for k in ks}
        for u in updates
    }
    seed_rates = by_update.get("eager", by_update[updates[0]])
    return {
        "updates": list(updates), "by_update": by_update,
        "hidden": list(hidden), "precision": precision, "batch_size": batch_size,
        "rounds": rounds, "window_s": window,
        "seed_updates_per_s": seed_rates,
        "matmul_peak": peak,
        # per update of K seeds: its FLOPs, the rate it ran at and that rate's share of the peak
        "flops": {
            str(k): {"per_update": flops[k],
                     "gflop_per_s": flops[k] * seed_rates[str(k)]["cpu"] / k / 1e9,
                     "share_of_peak": flops[k] * seed_rates[str(k)]["cpu"] / k / 1e9 / peak["best"]}
            for k in ks
        },
    }


if __name__ == "__main__":
    worker_main({"bare": bare})
