# The object model library of the APRIL cell: read by the simulator, which builds the
# objects from it, and by recognition, which matches sensed features against it.
# Each model is written in its own frame (m): z up, resting on z = 0. Faces list vertex
# indices counter-clockwise seen from outside (their normals, by the right-hand rule,
# point out). reflectance (0, 1]: of the surface, for the infrared sensors (1 = reference).
models:
  block:
    description: rectangular block, 10 x 6 x 5 cm
    reflectance: 0.8
    vertices:
      - [-0.05, -0.03, 0.00]   # 0
      - [ 0.05, -0.03, 0.00]   # 1
      - [ 0.05,  0.03, 0.00]   # 2
      - [-0.05,  0.03, 0.00]   # 3
      - [-0.05, -0.03, 0.05]   # 4
      - [ 0.05, -0.03, 0.05]   # 5
      - [ 0.05,  0.03, 0.05]   # 6
      - [-0.05,  0.03, 0.05]   # 7
    faces:
      - [0, 3, 2, 1]   # base
      - [4, 5, 6, 7]   # top
      - [0, 1, 5, 4]   # -y side
      - [1, 2, 6, 5]   # +x end
      - [2, 3, 7, 6]   # +y side
      - [3, 0, 4, 7]   # -x end

  box:
    # Faces wide enough for the frontal pair (72 mm apart) in both orientations of Fig. 3.
    description: rectangular box, 16 x 12 x 6 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06, 0.00]   # 0
      - [ 0.08, -0.06, 0.00]   # 1
      - [ 0.08,  0.06, 0.00]   # 2
      - [-0.08,  0.06, 0.00]   # 3
      - [-0.08, -0.06, 0.06]   # 4
      - [ 0.08, -0.06, 0.06]   # 5
      - [ 0.08,  0.06, 0.06]   # 6
      - [-0.08,  0.06, 0.06]   # 7
    faces:
      - [0, 3, 2, 1]   # base
      - [4, 5, 6, 7]   # top
      - [0, 1, 5, 4]   # -y side
      - [1, 2, 6, 5]   # +x end
      - [2, 3, 7, 6]   # +y side
      - [3, 0, 4, 7]   # -x end

  wedge:
    description: wedge, 10 x 6 cm base, 5 cm high at -x sloping down to +x
    reflectance: 0.8
    vertices:
      - [-0.05, -0.03, 0.00]   # 0
      - [ 0.05, -0.03, 0.00]   # 1
      - [ 0.05,  0.03, 0.00]   # 2
      - [-0.05,  0.03, 0.00]   # 3
      - [-0.05, -0.03, 0.05]   # 4
      - [-0.05,  0.03, 0.05]   # 5
    faces:
      - [0, 3, 2, 1]   # base
      - [1, 2, 5, 4]   # slope
      - [3, 0, 4, 5]   # -x back
      - [0, 1, 4]      # -y side
      - [2, 3, 5]      # +y side

  l_block:
    description: L-shaped block, 10 x 8 cm with a 5 x 4 cm notch, 5 cm high
    reflectance: 0.8
    vertices:
      - [0.00, 0.00, 0.00]   # 0
      - [0.10, 0.00, 0.00]   # 1
      - [0.10, 0.04, 0.00]   # 2
      - [0.05, 0.04, 0.00]   # 3
      - [0.05, 0.08, 0.00]   # 4
      - [0.00, 0.08, 0.00]   # 5
      - [0.00, 0.00, 0.05]   # 6
      - [0.10, 0.00, 0.05]   # 7
      - [0.10, 0.04, 0.05]   # 8
      - [0.05, 0.04, 0.05]   # 9
      - [0.05, 0.08, 0.05]   # 10
      - [0.00, 0.08, 0.05]   # 11
    faces:
      - [0, 5, 4, 3, 2, 1]         # base
      - [6, 7, 8, 9, 10, 11]       # top
      - [0, 1, 7, 6]               # -y side
      - [1, 2, 8, 7]               # +x end
      - [2, 3, 9, 8]               # notch, facing +y
      - [3, 4, 10, 9]              # notch, facing +x
      - [4, 5, 11, 10]             # +y side
      - [5, 0, 6, 11]              # -x side

  # Pairs the fixed 2D vision cannot tell apart: the same footprint at two heights (box,
  # tall_box); a block and a wedge on the same base (box, ramp; block, wedge); a block with
  # one chamfered edge (box, chamfered_box); an L block and its mirror image (l_block,
  # l_block_mirror). Non-convex: l_block, l_block_mirror, t_block.
  tall_box:
    description: rectangular box, 16 x 12 x 9 cm (the box's footprint, taller)
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06, 0.00]   # 0
      - [ 0.08, -0.06, 0.00]   # 1
      - [ 0.08,  0.06, 0.00]   # 2
      - [-0.08,  0.06, 0.00]   # 3
      - [-0.08, -0.06, 0.09]   # 4
      - [ 0.08, -0.06, 0.09]   # 5
      - [ 0.08,  0.06, 0.09]   # 6
      - [-0.08,  0.06, 0.09]   # 7
    faces:
      - [0, 3, 2, 1]   # base
      - [4, 5, 6, 7]   # top
      - [0, 1, 5, 4]   # -y side
      - [1, 2, 6, 5]   # +x end
      - [2, 3, 7, 6]   # +y side
      - [3, 0, 4, 7]   # -x end

  ramp:
    description: the box's base under a top sloping from 9 cm at -x to 3 cm at +x
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06, 0.00]   # 0
      - [ 0.08, -0.06, 0.00]   # 1
      - [ 0.08,  0.06, 0.00]   # 2
      - [-0.08,  0.06, 0.00]   # 3
      - [-0.08, -0.06, 0.09]   # 4
      - [ 0.08, -0.06, 0.03]   # 5
      - [ 0.08,  0.06, 0.03]   # 6
      - [-0.08,  0.06, 0.09]   # 7
    faces:
      - [0, 3, 2, 1]   # base
      - [4, 5, 6, 7]   # sloping top
      - [0, 1, 5, 4]   # -y side
      - [1, 2, 6, 5]   # +x end, 3 cm high
      - [2, 3, 7, 6]   # +y side
      - [3, 0, 4, 7]   # -x end, 9 cm high

  chamfered_box:
    description: the box, 16 x 12 x 6 cm, its +y top edge chamfered 2 x 2 cm
    reflectance: 0.8
    vertices:
      - [-0.08, -0.06, 0.00]   # 0
      - [ 0.08, -0.06, 0.00]   # 1
      - [ 0.08,  0.06, 0.00]   # 2
      - [-0.08,  0.06, 0.00]   # 3
      - [-0.08, -0.06, 0.06]   # 4
      - [ 0.08, -0.06, 0.06]   # 5
      - [ 0.08,  0.04, 0.06]   # 6
      - [-0.08,  0.04, 0.06]   # 7
      - [ 0.08,  0.06, 0.04]   # 8
      - [-0.08,  0.06, 0.04]   # 9
    faces:
      - [0, 3, 2, 1]      # base
      - [4, 5, 6, 7]      # top
      - [0, 1, 5, 4]      # -y side
      - [1, 2, 8, 6, 5]   # +x end
      - [7, 6, 8, 9]      # chamfer
      - [2, 3, 9, 8]      # +y side, 4 cm high
      - [3, 0, 4, 7, 9]   # -x end

  l_block_mirror:
    description: the L-shaped block's mirror image (its notch at -x), 10 x 8 x 5 cm
    reflectance: 0.8
    vertices:
      - [0.00, 0.00, 0.00]   # 0
      - [0.10, 0.00, 0.00]   # 1
      - [0.10, 0.08, 0.00]   # 2
      - [0.05, 0.08, 0.00]   # 3
      - [0.05, 0.04, 0.00]   # 4
      - [0.00, 0.04, 0.00]   # 5
      - [0.00, 0.00, 0.05]   # 6
      - [0.10, 0.00, 0.05]   # 7
      - [0.10, 0.08, 0.05]   # 8
      - [0.05, 0.08, 0.05]   # 9
      - [0.05, 0.04, 0.05]   # 10
      - [0.00, 0.04, 0.05]   # 11
    faces:
      - [0, 5, 4, 3, 2, 1]         # base
      - [6, 7, 8, 9, 10, 11]       # top
      - [0, 1, 7, 6]               # -y side
      - [1, 2, 8, 7]               # +x side
      - [2, 3, 9, 8]               # +y end
      - [3, 4, 10, 9]              # notch, facing -x
      - [4, 5, 11, 10]             # notch, facing +y
      - [5, 0, 6, 11]              # -x end

  t_block:
    description: T-shaped block, a 16 x 6 cm bar on a 6 x 6 cm stem, 5 cm high
    reflectance: 0.8
    vertices:
      - [0.05, 0.00, 0.00]   # 0
      - [0.11, 0.00, 0.00]   # 1
      - [0.11, 0.06, 0.00]   # 2
      - [0.16, 0.06, 0.00]   # 3
      - [0.16, 0.12, 0.00]   # 4
      - [0.00, 0.12, 0.00]   # 5
      - [0.00, 0.06, 0.00]   # 6
      - [0.05, 0.06, 0.00]   # 7
      - [0.05, 0.00, 0.05]   # 8
      - [0.11, 0.00, 0.05]   # 9
      - [0.11, 0.06, 0.05]   # 10
      - [0.16, 0.06, 0.05]   # 11
      - [0.16, 0.12, 0.05]   # 12
      - [0.00, 0.12, 0.05]   # 13
      - [0.00, 0.06, 0.05]   # 14
      - [0.05, 0.06, 0.05]   # 15
    faces:
      - [0, 7, 6, 5, 4, 3, 2, 1]          # base
      - [8, 9, 10, 11, 12, 13, 14, 15]    # top
      - [0, 1, 9, 8]                      # stem, -y
      - [1, 2, 10, 9]                     # stem, +x
      - [2, 3, 11, 10]                    # bar underside, -y (right)
      - [3, 4, 12, 11]                    # bar, +x end
      - [4, 5, 13, 12]                    # bar, +y
      - [5, 6, 14, 13]                    # bar, -x end
      - [6, 7, 15, 14]                    # bar underside, -y (left)
      - [7, 0, 8, 15]                     # stem, -x
