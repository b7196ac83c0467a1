"""The ROS side every APRIL node shares: ``run_node`` (the main loop and its executors),
``parameters`` (read-only parameters with descriptors) and ``messages`` (numpy arrays to
and from messages). The science stays in the pure packages; this is the shell's kit."""
