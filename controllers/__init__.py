"""The distributed run's processes: follower controllers and leaders over zenoh + MAVLink, and the
``fomuav run`` launcher.

Modules (each one concept):

- ``follower`` / ``follower_cli``: one follower controller process (``fomuav controller``);
- ``leader`` / ``leader_cli``: one leader process (``fomuav leader``);
- ``vehicle_link``: a controller's MAVLink link to its vehicle (handshake, arming, lockstep);
- ``process``: what UAV processes share (arguments, stop signals, zenoh endpoints);
- ``launcher``: spawning and supervising processes (liveliness, exits, signals);
- ``gather``: a RunResult and run statistics from the processes' logs;
- ``run_cli``: ``fomuav run`` (plan, run, gather, the simulator's run directory);
- ``swarm``: generated scenarios of any size (tests, benchmarks).

Nothing is re-exported here: import from the modules.
"""

__all__: list[str] = []
