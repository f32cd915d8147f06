"""Motion: from a joint path to a verified, timed trajectory (TOPP-RA under the UR5e limits,
500 Hz samples re-checked for limits and collisions), and one query solved end to end (plan,
repair, time, verify). May import ``world``, ``learning`` and ``planning``."""
