# Params file for `palpation phantoms generate` (palpation_ros/phantoms/generate.py): the ranges random
# phantoms are drawn from, each [low, high] drawn uniformly. Reasons in docs/examination.md
# ("Generated phantoms"). Units are in the names: m, Pa, deg, rad.
generate:
  ros__parameters:
    dome_share: 0.5                    # the rest are blocks
    no_inclusion_share: 0.15           # phantoms with no inclusion at all; the others have 1..max_inclusions
    max_inclusions: 3
    # Shape. The top stays <= 45 mm above the table, 15 mm under the ready pad (teleop.yaml's
    # ready_joint_positions_rad put it 60 mm up), so both arms start above any phantom.
    block_size_m: [0.10, 0.17]         # each side (x, y) drawn on its own; existing blocks 0.10-0.15 x 0.15-0.18
    block_thickness_m: [0.03, 0.045]   # >= 28 mm: the deepest, largest inclusion (10 + 15 mm) and its gel below fit
    dome_radius_m: [0.055, 0.085]      # the cap (breast_dome: 85 mm)
    dome_height_m: [0.015, 0.03]       # the cap's height over the base (breast_dome: 30 mm), capped by the slope
    dome_base_thickness_m: [0.01, 0.015]
    dome_rim_m: [0.005, 0.015]         # flat base around the cap, each side (breast_dome: 15 mm)
    max_dome_slope_deg: 30.0           # the surface-following replay and the map were checked on <= 30°
    youngs_modulus_pa: [35000.0, 65000.0]  # one layer; the existing phantoms are 35, 40 and 60 kPa
    friction_coefficient: 0.3          # paper on silicone, as every existing phantom
    # Pose: the whole top face (a block's face at its yaw, a dome's cap), inside this box of the follower's
    # world (on the table; a dome's flat base may reach 56 mm beyond it).
    # The pad pointing down reaches x 0.35-0.70 m, |y| <= 0.35 m from the ready pose at heights
    # 0-0.10 m (IK >= 0.15 rad inside the joint limits), and presses at 3.5 N within 1.7 mm of its
    # target on a block's corners at x 0.415-0.635, |y| 0.185 m. Tilted 30° to a dome's flank that
    # faces the robot it needs room: at x 0.38 m it missed by 4.9 mm (wrist joint 6 at its limit), at
    # 0.40-0.43 m by 2.7-2.9 mm, within breast_dome's 0.9-3.1 mm round its steepest ring; hence
    # x >= 0.40 m for the top face (a dome's steepest flank >= 0.42 m).
    # The wrist camera's picture from 0.35 m over any phantom in the box stays on the table (x 0.05-0.85 m).
    reach_x_m: [0.40, 0.65]
    reach_y_m: [-0.2, 0.2]
    yaw_rad: [-3.14159, 3.14159]
    # Hard spheres (the contact model's inclusions are rigid: no modulus to draw).
    inclusion_diameter_m: [0.005, 0.015]
    silicone_over_inclusion_m: [0.003, 0.010]  # surface to the sphere's top (depth_m - diameter_m / 2)
    min_gel_below_m: 0.003             # silicone left under the sphere
    # Sites (inclusions and free sites) keep their centres this far from the top face's edge (a block's
    # face, a dome's cap rim): >= the pad's half-diagonal (16.9 mm for 18.8 x 28.2 mm), so a pad centred
    # on a site lies wholly on the top face at any yaw.
    edge_margin_m: 0.02
    # ... and this far from each other (centre to centre): more than the pad's 28.2 mm length, so a pad
    # centred on one never covers another's centre, and two inclusions' rims are >= 15 mm apart.
    min_separation_m: 0.03
    free_sites: [2, 4]                 # inclusion-free sites to place (fewer where no more fit)
    grid_resolution_m: 0.001           # as every existing phantom
    cloud_spacing_m: 0.002
