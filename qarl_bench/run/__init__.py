"""Running a plan: the driver (the only writer of the store), the executors, and the worker that
trains and evaluates a trial group."""
