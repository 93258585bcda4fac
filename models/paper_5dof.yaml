# The paper's 5-DOF example: a Pioneer 3-DX differential-drive base carrying
# two joints of a Cyton arm (Salazar-Silva et al., "Wheeled mobile manipulator
# modeling for task space control", Section 5, Tables 1 and 2).
#
# Assumptions the paper leaves open (each is the natural reading):
#  - Standard (Spong) Denavit-Hartenberg convention: the paper builds the model
#    with Corke's Robotics Toolbox and cites Spong et al. (2006), both standard.
#  - Frame {0} sits on the floor, placed so that d1 and d2 are world x and y and
#    theta3 is the heading about world up: z0 = x_W, y0 = y_W, x0 = -z_W,
#    i.e. a +90 deg rotation about world y.
#  - Table 2 row 3 is the base: a uniform box 445 (along the heading x3) x
#    393 (across, y3) x 237 (up, z3) mm, centred on the axle midpoint (the
#    point whose lateral velocity eq. 12 sets to zero) and resting on the floor.
#    Since d3 = 237 mm puts frame {3} on top of the box, its centre of mass
#    is 118.5 mm below frame {3}.
#  - Table 2 rows 4 and 5 are uniform boxes length x 50 x 50 mm spanning their
#    link from joint to joint: in standard DH frame {i} sits at the far end of
#    link i, so the centre is at -a_i/2 along x_i.
#  - The arm boxes are drawn 25 mm higher than their centres of mass so they
#    sit on the base's top face instead of inside it; the arm moves in a
#    horizontal plane, so the height of its mass changes nothing in D(q).
#  - Links 1 and 2 are massless virtual links (the prismatic "joints" of the
#    floor); the paper gives them no data.
#  - The arm moves in a horizontal plane, so gravity does no work (g(q) = 0).
#  - Wheels are drawn for looks only (Pioneer 3-DX: 195 mm wheels, 40 mm wide
#    as drawn); the model is the paper's unicycle (eq. 12-13), wheel inertia is
#    not modelled. They are drawn where the model puts them: centred at
#    +-axle_track/2 = +-190.5 mm across and one wheel radius above the floor
#    (-139.5 mm = 97.5 - 237 below frame {3}), so partly inside the 393 mm box.
name: paper_5dof
length_unit: mm        # a, d, sizes and positions below are in mm, as printed
angle_unit: rad        # alpha and theta accept expressions such as -pi/2
dh_convention: standard

# Table 1: one row per joint i = 1..5, fields as in the paper's columns.
joints:
  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0,   theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: pi/2,  a: 0,   theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: 0,     a: 0,   theta: 0,     d: 237}
  - {name: theta4, type: revolute,  alpha: 0,     a: 150, theta: 0,     d: 0}
  - {name: theta5, type: revolute,  alpha: 0,     a: 168, theta: 0,     d: 0}

# Table 2: the bodies rigidly attached to DH frame {i} of the named joint.
links:
  - joint: theta3                     # the Pioneer 3-DX base
    mass: 9.0
    box: [445, 393, 237]
    center_of_mass: [0, 0, -118.5]
    visuals:
      - {shape: box, size: [445, 393, 237], position: [0, 0, -118.5], color: [0.75, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, 190.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, -190.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
  - joint: theta4                     # Cyton link, shoulder to elbow
    mass: 0.1
    box: [150, 50, 50]
    center_of_mass: [-75, 0, 0]
    visuals:
      - {shape: box, size: [150, 50, 50], position: [-75, 0, 25], color: [0.7, 0.7, 0.75, 1.0]}
  - joint: theta5                     # Cyton link, elbow to end effector
    mass: 0.1
    box: [168, 50, 50]
    center_of_mass: [-84, 0, 0]
    visuals:
      - {shape: box, size: [168, 50, 50], position: [-84, 0, 25], color: [0.5, 0.5, 0.55, 1.0]}
      - {shape: sphere, size: [20], position: [0, 0, 25], color: [0.9, 0.6, 0.1, 1.0]}

base:
  joints: [d1, d2, theta3]            # x, y, heading of the floor "manipulator"
  kind: differential_drive            # eq. 12: no lateral slip at the axle midpoint
  wheel_radius: 97.5                  # 195 mm wheels (Pioneer 3-DX datasheet)
  axle_track: 381                     # an assumption: the paper gives none; only wheel speeds and
                                      # torques (log.npz) use it, never the unicycle model

world_from_frame0:
  translation: [0, 0, 0]
  rotation: !Rpy {deg: [0, 90, 0]}

task:
  kind: planar_posture                # r = (x_e, y_e, psi_e), psi_e = theta3 + theta4 + theta5
  end_effector_offset: [0, 0, 0]      # the end effector is the origin of frame {5}
