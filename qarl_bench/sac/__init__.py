"""Soft actor-critic batched over K seeds, and the training rollouts every SAC-family algorithm
(SAC, RARL, QARL, Force-Curriculum, CAT, MixedNE-LD) shares."""

from qarl_bench.sac.agent import EpisodePlan, SACFamilyAgent, SACPolicy, TwoPhaseAgent
from qarl_bench.sac.buffer import Batch, ReplayBuffer, make_rows
from qarl_bench.sac.engine import PhaseResult, run_phase
from qarl_bench.sac.learner import SAC, SACParams
from qarl_bench.sac.nets import BatchedLinear, BatchedMLP, TanhGaussianActor, TwinCritic

__all__ = [
    "SAC",
    "Batch",
    "BatchedLinear",
    "BatchedMLP",
    "EpisodePlan",
    "PhaseResult",
    "ReplayBuffer",
    "SACFamilyAgent",
    "SACParams",
    "SACPolicy",
    "TanhGaussianActor",
    "TwinCritic",
    "TwoPhaseAgent",
    "make_rows",
    "run_phase",
]
