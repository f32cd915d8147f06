"""Recording: everything that writes what a run did for people and tools to read: trajectory
MCAP files (ROS 2 messages for Foxglove, Rerun and ``ros2 bag play``), Rerun recordings, and the
MCAP episode logs of the experiments. The only layer besides ``experiments`` that writes files.
May import ``world``, ``learning``, ``planning`` and ``motion``."""
