import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("OMP_NUM_THREADS", "1")
# The cost calibration (qarl_bench.run.cost) is cached per host: tests keep theirs out of the user's
# cache directory, and share it between sessions on one machine.
os.environ.setdefault("QARL_BENCH_CACHE_DIR", os.path.join(tempfile.gettempdir(), "qarl-bench-test-cache"))
