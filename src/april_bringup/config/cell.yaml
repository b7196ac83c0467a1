# The cell that `ros2 run april_bringup cell` brings up (here: `april run april_bringup
# cell`). `--config FILE` reads another file like this one; `--scene` and `--seed`
# override it. The nodes are april_sim's, april_control's, april_sensing's and
# april_recognition's; their parameters are described by `ros2 param describe`.

# A scene of april_sim's config/scenes (by name) or a scene file.
scene: default
# The simulator's seed (sensor noise, positioning error, the vision's noise).
seed: 1
# The simulator's time: synchronous (steps as fast as the loop answers), lockstep or
# realtime.
time_mode: synchronous
# The nodes to start, by their names here: sim, controller, sensing, recognition,
# recognize.
nodes: [sim, controller, sensing, recognition, recognize]
# The executor of the process, or of each process: single, multi or events
# (rclpy.experimental's EventsExecutor, the fastest: README, "The cell"). `--executor`
# overrides it.
executor: events
# false: every node in this one process, on one executor; true: each node in a process of
# its own, supervised (one that ends stops the cell).
processes: false
# Extra parameters per node, by the names above, e.g. {sensing: {speed: 0.04}}.
parameters: {}
