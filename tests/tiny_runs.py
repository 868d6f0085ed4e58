"""Overrides that make an MDB run of the app take seconds, for the tests that run one."""

#: 3 iterations of a population of 30, two evaluation episodes of 3 steps, short rollouts.
TINY_MDB = [
    "mdb.iterations=3",
    "pbga.population=30",
    "mdb.evaluation_episodes=2",
    "mdb.evaluation_steps=3",
    "mdb.trace_steps=5",
    "mdb.start_perceptions=4",
    "mdb.horizon=2",
    "progress=none",
]
