"""``fomuav run``: planning, starting and supervising the distributed run's processes.

Modules (each one concept):

- ``run_cli``: ``fomuav run`` (plan, run, gather, the simulator's run directory);
- ``launcher``: spawning and supervising processes (liveliness, exits, signals);
- ``gather``: a RunResult and run statistics from the processes' logs;
- ``swarm``: generated scenarios of any size (tests, benchmarks).

Nothing is re-exported here: import from the modules.
"""

__all__: list[str] = []
