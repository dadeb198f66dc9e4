"""One process per robot: the per-robot controller over a middleware (Zenoh, ROS 2's ``rmw_zenoh``), simulated
robots, and the commands that start a fleet.  Needs the ``runtime`` extra (eclipse-zenoh, rosbags).

* :mod:`.fleet` — fleet files (a scenario with robot names and a ``fleet:`` section);
* :mod:`.wire` — messages (CDR), keys, ROS 2 attachments;
* :mod:`.node` — one robot's control loop, the neighbour table and its dropout policy, the rate limiter;
* :mod:`.sim` — simulated robots (what ``fleet-sim`` runs) and an in-process bus;
* :mod:`.zenoh_backend` — the Zenoh transport, ``agent`` and ``fleet-sim`` processes;
* :mod:`.launch` — ``deadlock-cbf fleet``: the simulator and one process per robot, started and stopped together.
"""
