"""qarl-bench: a declarative benchmark suite for robust adversarial reinforcement learning."""

__version__ = "0.1.0"
