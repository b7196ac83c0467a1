# A second model library: ten look-alikes on one footprint, the box's 16 x 12 cm base
# (x from -8 to 8 cm, y from -6 to 6 cm), which the fixed vision cannot tell apart (the
# same length, width and area) and whose tops the frontal pair can sense (8.2 cm of face
# all round a spot: half the pair's 7.2 cm span and a margin). They differ in height
# (box_4, box_6, box_8), a top sloping along the length or across it (ramp_x, ramp_y), a
# chamfer on a long top edge, on a short one, on both short ones (chamfer_long,
# chamfer_short, chamfer_ends), a step (step) and a ridge (ridge). Four have their top in
# one plane 8 cm up (box_8, chamfer_long, chamfer_ends, the step's upper part): a top
# tells them apart from the others, not from each other; their edges, where a crossing
# finds them, do. Three tops lean a few degrees (ramp_x, ramp_y, the ridge's long roof:
# 3.6, 3.6 and 2.3 deg): a goal for a level top meets them as planned and senses them.
#
# Chosen so that the cell can sense what tells them apart (april_recognition.sensable):
# none over 8 cm, so that no side face has room for the pair and what is sensed is sensed
# from above; the sloped tops under 5 deg (a face met at a slant of more is a miss for
# the goal, april_recognition.predictions' USABLE_ANGLE); the step's 3 cm riser 5 cm from
# the middle and the ridge 4.5 cm, outside the circle the pair's beams sweep round a
# top's central spot (4.1 cm in radius): a step under it would bar the goal, a ridge
# would bias the plane sensed.
#
# The format is models.yaml's (april_description.models): each model in its own frame
# (m), z up, resting on z = 0; faces listed counter-clockwise seen from outside.
models:

  box_4:
    description: rectangular box, 16 x 12 x 4 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.04]   # 4
      - [ 0.08, -0.06,  0.04]   # 5
      - [ 0.08,  0.06,  0.04]   # 6
      - [-0.08,  0.06,  0.04]   # 7
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # top
      - [0, 1, 5, 4]          # -y side
      - [1, 2, 6, 5]          # +x end
      - [2, 3, 7, 6]          # +y side
      - [3, 0, 4, 7]          # -x end

  box_6:
    description: rectangular box, 16 x 12 x 6 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.06]   # 4
      - [ 0.08, -0.06,  0.06]   # 5
      - [ 0.08,  0.06,  0.06]   # 6
      - [-0.08,  0.06,  0.06]   # 7
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # top
      - [0, 1, 5, 4]          # -y side
      - [1, 2, 6, 5]          # +x end
      - [2, 3, 7, 6]          # +y side
      - [3, 0, 4, 7]          # -x end

  box_8:
    description: rectangular box, 16 x 12 x 8 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.08]   # 4
      - [ 0.08, -0.06,  0.08]   # 5
      - [ 0.08,  0.06,  0.08]   # 6
      - [-0.08,  0.06,  0.08]   # 7
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # top
      - [0, 1, 5, 4]          # -y side
      - [1, 2, 6, 5]          # +x end
      - [2, 3, 7, 6]          # +y side
      - [3, 0, 4, 7]          # -x end

  ramp_x:
    description: a top sloping along the length, from 8 cm high at -x to 7 cm at +x (3.6 deg)
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.08]   # 4
      - [ 0.08, -0.06,  0.07]   # 5
      - [ 0.08,  0.06,  0.07]   # 6
      - [-0.08,  0.06,  0.08]   # 7
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # sloping top
      - [0, 1, 5, 4]          # -y side
      - [1, 2, 6, 5]          # +x end, 7 cm high
      - [2, 3, 7, 6]          # +y side
      - [3, 0, 4, 7]          # -x end, 8 cm high

  ramp_y:
    description: a top sloping across the width, from 8 cm high at -y to 7.25 cm at +y (3.6 deg)
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.0000]   # 0
      - [ 0.08, -0.06,  0.0000]   # 1
      - [ 0.08,  0.06,  0.0000]   # 2
      - [-0.08,  0.06,  0.0000]   # 3
      - [-0.08, -0.06,  0.0800]   # 4
      - [ 0.08, -0.06,  0.0800]   # 5
      - [ 0.08,  0.06,  0.0725]   # 6
      - [-0.08,  0.06,  0.0725]   # 7
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # sloping top
      - [0, 1, 5, 4]          # -y side, 8 cm high
      - [1, 2, 6, 5]          # +x end
      - [2, 3, 7, 6]          # +y side, 7.25 cm high
      - [3, 0, 4, 7]          # -x end

  chamfer_long:
    description: box_8 with its +y top edge (a long one) chamfered 2 x 2 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.08]   # 4
      - [ 0.08, -0.06,  0.08]   # 5
      - [ 0.08,  0.04,  0.08]   # 6
      - [-0.08,  0.04,  0.08]   # 7
      - [ 0.08,  0.06,  0.06]   # 8
      - [-0.08,  0.06,  0.06]   # 9
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # top, 16 x 10 cm
      - [0, 1, 5, 4]          # -y side
      - [1, 2, 8, 6, 5]       # +x end
      - [7, 6, 8, 9]          # chamfer
      - [2, 3, 9, 8]          # +y side, 6 cm high
      - [3, 0, 4, 7, 9]       # -x end

  chamfer_short:
    description: a box 16 x 12 x 7 cm with its +x top edge (a short one) chamfered 3 x 3 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.07]   # 4
      - [ 0.05, -0.06,  0.07]   # 5
      - [ 0.05,  0.06,  0.07]   # 6
      - [-0.08,  0.06,  0.07]   # 7
      - [ 0.08, -0.06,  0.04]   # 8
      - [ 0.08,  0.06,  0.04]   # 9
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 6, 7]          # top, 13 x 12 cm
      - [5, 8, 9, 6]          # chamfer
      - [0, 1, 8, 5, 4]       # -y side
      - [1, 2, 9, 8]          # +x end, 4 cm high
      - [2, 3, 7, 6, 9]       # +y side
      - [3, 0, 4, 7]          # -x end

  chamfer_ends:
    description: box_8 with both short top edges (at +x and -x) chamfered 2.5 x 2.5 cm
    reflectance: 0.8
    vertices:
      - [-0.080, -0.060,  0.000]   # 0
      - [ 0.080, -0.060,  0.000]   # 1
      - [ 0.080,  0.060,  0.000]   # 2
      - [-0.080,  0.060,  0.000]   # 3
      - [-0.080, -0.060,  0.055]   # 4
      - [-0.055, -0.060,  0.080]   # 5
      - [ 0.055, -0.060,  0.080]   # 6
      - [ 0.080, -0.060,  0.055]   # 7
      - [ 0.080,  0.060,  0.055]   # 8
      - [ 0.055,  0.060,  0.080]   # 9
      - [-0.055,  0.060,  0.080]   # 10
      - [-0.080,  0.060,  0.055]   # 11
    faces:
      - [0, 3, 2, 1]            # base
      - [5, 6, 9, 10]           # top, 11 x 12 cm
      - [6, 7, 8, 9]            # +x chamfer
      - [11, 4, 5, 10]          # -x chamfer
      - [0, 1, 7, 6, 5, 4]      # -y side
      - [2, 3, 11, 10, 9, 8]    # +y side
      - [1, 2, 8, 7]            # +x end, 5.5 cm high
      - [3, 0, 4, 11]           # -x end, 5.5 cm high

  step:
    description: a step across the length, 8 cm high from -x to 3 cm short of +x, 5 cm there
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06,  0.00]   # 0
      - [ 0.08, -0.06,  0.00]   # 1
      - [ 0.08,  0.06,  0.00]   # 2
      - [-0.08,  0.06,  0.00]   # 3
      - [-0.08, -0.06,  0.08]   # 4
      - [ 0.05, -0.06,  0.08]   # 5
      - [ 0.05, -0.06,  0.05]   # 6
      - [ 0.08, -0.06,  0.05]   # 7
      - [ 0.08,  0.06,  0.05]   # 8
      - [ 0.05,  0.06,  0.05]   # 9
      - [ 0.05,  0.06,  0.08]   # 10
      - [-0.08,  0.06,  0.08]   # 11
    faces:
      - [0, 3, 2, 1]          # base
      - [4, 5, 10, 11]        # upper top, 13 x 12 cm
      - [5, 6, 9, 10]         # riser, facing +x, 3 cm
      - [6, 7, 8, 9]          # lower top, 3 x 12 cm
      - [1, 2, 8, 7]          # +x end, 5 cm high
      - [3, 0, 4, 11]         # -x end, 8 cm high
      - [0, 1, 7, 6, 5, 4]    # -y side
      - [2, 3, 11, 10, 9, 8]  # +y side

  ridge:
    description: a roof across the width, its ridge 7.5 cm high 3.5 cm from +x, eaves 7 and 5 cm
    reflectance: 0.8
    vertices:
      - [-0.080, -0.060,  0.000]   # 0
      - [ 0.080, -0.060,  0.000]   # 1
      - [ 0.080,  0.060,  0.000]   # 2
      - [-0.080,  0.060,  0.000]   # 3
      - [-0.080, -0.060,  0.070]   # 4
      - [ 0.080, -0.060,  0.050]   # 5
      - [ 0.080,  0.060,  0.050]   # 6
      - [-0.080,  0.060,  0.070]   # 7
      - [ 0.045, -0.060,  0.075]   # 8
      - [ 0.045,  0.060,  0.075]   # 9
    faces:
      - [0, 3, 2, 1]          # base
      - [5, 6, 9, 8]          # short roof, down to +x (36 deg)
      - [4, 8, 9, 7]          # long roof, down to -x (2.3 deg)
      - [0, 1, 5, 8, 4]       # -y side
      - [2, 3, 7, 9, 6]       # +y side
      - [1, 2, 6, 5]          # +x end, 5 cm high
      - [3, 0, 4, 7]          # -x end, 7 cm high