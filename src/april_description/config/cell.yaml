# The APRIL cell: what the PUMA 560 carries (paper, Fig. 1), read by the URDF generator,
# the simulator, the compliance controller and the sensing strategies. One source.
# Units: m, rad (an angle may be written deg(6)), s.
# Frames: flange = PUMA DH frame 6 (the wrist centre); tool = the compliance frame R:
# origin between the finger tips, z along the approach (out of the palm), y along the
# finger opening from the right finger to the left, x = y cross z.

gripper:
  # The gripper sits straight on the flange, as in Fig. 1 of the paper: within the PUMA's
  # published joint limits the tool points straight down over the whole table and turns
  # there through 300-360 deg of yaw (benchmarks/reachability.py). mount_pitch would turn
  # it on a bracket about the flange y axis (45 deg: 225-360 deg of yaw; 90 deg: 165-240);
  # the tool origin is flange_to_tool along the gripper's z.
  mount_pitch: 0.0
  flange_to_tool: 0.20      # wrist centre to the finger tips
  palm: [0.05, 0.10, 0.06]  # x, y, z size of the palm block, which ends where the fingers begin
  # The opening, between the fingers' inner faces: each finger moves half of it along the
  # tool's y, symmetrically about it, carrying its sensors. The frontal pair's span is the
  # opening plus finger_thickness (72 mm at the default). The gripper starts at default;
  # the sensing server narrows it for a face too small for the default pair (a plane needs
  # the span and a margin all round). The cell is non-contact: the fingers never close on
  # anything (an opening they would touch something on the way to is refused).
  # A plain number instead of the mapping is a gripper whose fingers do not move.
  opening:
    default: 0.06
    min: 0.0                # fingers together: the pair spans one finger_thickness
    max: 0.08
    speed: 0.05             # m/s of opening (each finger at half of it)
  finger_length: 0.09       # palm to tip, along tool z
  finger_thickness: 0.012   # along tool y
  finger_width: 0.025       # along tool x
  sensor_inset: 0.012       # internal and external sensors sit this far behind the tip

robot:
  # The robot positioning error: the reported tool pose is the true one composed with a
  # random differential location of these standard deviations (tool frame; m, m, m, rad,
  # rad, rad), varying with this correlation time (s) as the robot moves.
  positioning_std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]
  positioning_correlation_time: 2.0

sensors:
  # Every sensor takes these values unless it sets its own.
  defaults:
    min_range: 0.02            # closer than this reads -Inf (REP 117)
    max_range: 0.30            # no return beyond this: +Inf
    field_of_view: deg(6)      # full cone angle of the beam
    ray_rings: 2               # rays cast per reading: the axis and rings of 6, 12, ... rays
    noise_std: 0.001           # standard deviation at reference_distance, normal incidence,
    reference_distance: 0.05   #   reflectance 1 ...
    noise_exponent: 2.0        #   growing as (distance / reference_distance) ** noise_exponent
    #                             and as 1 / sqrt(reflectance * cos(incidence))
    detection_threshold: 1.0   # a ray returns if reflectance cos(incidence) (max_range/d)^2 >= it
    intensity_bias: 0.0        # 0: distance independent of the return's strength
    #                            (triangulation); 1: read from intensity, so darker or tilted
    #                            surfaces read farther: d / sqrt(reflectance cos(incidence))
    partial_return: 0.3        # a beam with less than this weight returning reads NaN
  # The six sensors of the paper: front (along the approach), internal (facing each other),
  # external (facing out), on the right and left fingers.
  rf: {finger: right, face: front}
  lf: {finger: left, face: front}
  rc: {finger: right, face: internal}
  lc: {finger: left, face: internal}
  re: {finger: right, face: external}
  le: {finger: left, face: external}
