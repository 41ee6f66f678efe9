"""A test plugin (a local plugin folder of its own): algorithms that fail on purpose, each one way.

``faulty`` is the random agent, except for the seeds named in its ``faults`` parameter, which at
iteration ``at`` raise, report a nan loss, hang, exit the process or crash it in native code; ``exit-once``
exits only the first time (it leaves a marker in the folder ``QARL_BENCH_TEST_FAULTS`` names). Faults
fire only while ``QARL_BENCH_TEST_FAULTS`` is set, so that ``--rerun-failed`` without it succeeds.
``late`` delivers its evaluation rows and last curve rows seconds after its result (a slow transport).
``ballast`` carries a large tensor in its checkpoints, so that a kill lands while one is written.
"""

from __future__ import annotations

import ctypes
import os
import threading
import time
from pathlib import Path
from typing import Literal

from pydantic import Field

from qarl_bench.api import AlgorithmComponent, Capabilities, CurveEvent, EvalEvent
from qarl_bench.builtins.random_agent import RandomAgent, RandomParams
from qarl_bench.hookspecs import hookimpl

Fault = Literal["raise", "nan", "hang", "exit", "exit-once", "segfault"]


class FaultyParams(RandomParams):
    faults: dict[int, Fault] = Field(default_factory=dict, description="seed -> how it fails")
    at: int = Field(1, description="the iteration at which it fails")


class Faulty(RandomAgent):
    def __init__(self, params: FaultyParams, ctx):
        super().__init__(params, ctx)
        self.fault = params.faults.get(ctx.seeds[0]) if os.environ.get("QARL_BENCH_TEST_FAULTS") else None
        self.at, self.seed = params.at, ctx.seeds[0]

    def train_iteration(self, iteration):
        records = super().train_iteration(iteration)
        if iteration != self.at or self.fault is None:
            return [{**r, "loss/test": 0.5} for r in records]
        if self.fault == "raise":
            raise RuntimeError(f"boom at iteration {iteration}")
        if self.fault == "hang":
            while True:
                time.sleep(1)
        if self.fault == "exit":
            os._exit(3)
        if self.fault == "exit-once":
            marker = Path(os.environ["QARL_BENCH_TEST_FAULTS"]) / f"exited-{self.seed}"
            if not marker.exists():
                marker.touch()
                os._exit(4)
            return [{**r, "loss/test": 0.5} for r in records]
        if self.fault == "segfault":
            ctypes.string_at(0)
        return [{**r, "loss/test": float("nan")} for r in records]


class Late(RandomAgent):
    """Sends its evaluation rows and its last iteration's curve rows 3 s late, from another thread."""

    DELAY_S = 3.0

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        import multiprocessing
        from multiprocessing.connection import Connection

        if multiprocessing.parent_process() is None or getattr(Connection.send, "late", False):
            return  # only a worker process sends events down a pipe; patch it once
        original, lock = Connection.send, threading.Lock()
        last = ctx.budget.iterations - 1

        def locked(conn, message):
            with lock:
                original(conn, message)

        def send(conn, message):
            event = message[1] if isinstance(message, tuple) and message[0] == "event" else None
            if isinstance(event, EvalEvent) or (isinstance(event, CurveEvent) and event.iteration == last):
                threading.Timer(self.DELAY_S, locked, (conn, message)).start()
            else:
                locked(conn, message)

        send.late = True
        Connection.send = send


class BallastParams(RandomParams):
    megabytes: int = Field(64, description="size of the tensor every checkpoint carries")


class Ballast(RandomAgent):
    def __init__(self, params: BallastParams, ctx):
        super().__init__(params, ctx)
        self.megabytes = params.megabytes

    def state_dict(self):
        import torch

        return {**super().state_dict(), "ballast": torch.ones(self.megabytes * 2**18)}


@hookimpl
def register_algorithms(registry):
    caps = Capabilities(seed_batching=False, updates_per_env_step=0.0)
    registry.add_algorithm(AlgorithmComponent(
        name="faulty", description="fails on purpose (a test plugin)", params=FaultyParams,
        build=Faulty, capabilities=caps))
    registry.add_algorithm(AlgorithmComponent(
        name="late", description="delivers its last rows late (a test plugin)", params=RandomParams,
        build=Late, capabilities=caps))
    registry.add_algorithm(AlgorithmComponent(
        name="ballast", description="heavy checkpoints (a test plugin)", params=BallastParams,
        build=Ballast, capabilities=Capabilities(seed_batching=True, updates_per_env_step=0.0)))
