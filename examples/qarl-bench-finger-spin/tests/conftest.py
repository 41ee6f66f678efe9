pytest_plugins = ["qarl_bench.testing"]
