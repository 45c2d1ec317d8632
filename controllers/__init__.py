"""The distributed run's controller processes: follower controllers and leaders over zenoh +
MAVLink (the ``fomuav run`` launcher is ``fomuav_link.launch``).

Modules (each one concept):

- ``follower`` / ``follower_cli``: one follower controller process (``fomuav controller``);
- ``leader`` / ``leader_cli``: one leader process (``fomuav leader``);
- ``vehicle_client``: a controller's MAVLink link to its vehicle (handshake, arming, lockstep);
- ``process``: what UAV processes share (arguments, stop signals, zenoh endpoints);

Nothing is re-exported here: import from the modules.
"""

__all__: list[str] = []
