# A car-like (bicycle / Ackermann) variant of the paper robot: the same base
# box and two-link arm (models/paper_5dof.yaml, Tables 1 and 2), driven by a
# rear axle and one steered front wheel instead of two differential wheels.
#
#  - q = (x, y, heading, delta, theta4, theta5): x, y is the REAR axle midpoint
#    (where the rear no-lateral-slip constraint acts), delta the steering angle.
#  - The steering row (delta) follows the heading row and is a branch of the
#    chain: its parent is the front-axle frame {3}·Tx(wheelbase), it must be
#    revolute with alpha = a = 0 (d places the wheel centre below frame {3}),
#    and theta4 still hangs on frame {3}.
#  - eta = (v, delta_dot, theta4_dot, theta5_dot): rear-axle speed, steering
#    rate, arm rates. S(q) has tan(delta)/wheelbase: singular at delta = ±90°.
#  - The steered wheel assembly has mass (a massless steering body would make
#    the mass matrix singular in delta); its inertia is a 195 x 40 x 195 mm box.
name: car_like_6dof
length_unit: mm
angle_unit: rad
dh_convention: standard

joints:
  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0,   theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: pi/2,  a: 0,   theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: 0,     a: 0,   theta: 0,     d: 237}
  - {name: delta,  type: revolute,  alpha: 0,     a: 0,   theta: 0,     d: -139.5}
  - {name: theta4, type: revolute,  alpha: 0,     a: 150, theta: 0,     d: 0}
  - {name: theta5, type: revolute,  alpha: 0,     a: 168, theta: 0,     d: 0}

links:
  - joint: theta3                     # body box, rear axle at its back third
    mass: 9.0
    box: [445, 393, 237]
    center_of_mass: [150, 0, -118.5]
    visuals:
      - {shape: box, size: [445, 393, 237], position: [150, 0, -118.5], color: [0.1, 0.3, 0.75, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, 221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, -221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
  - joint: delta                      # the steered front wheel (drawn outside the box, in front)
    mass: 0.5
    box: [195, 40, 195]
    visuals:
      - {shape: cylinder, size: [97.5, 40], position: [0, 0, 0], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
  - joint: theta4
    mass: 0.1
    box: [150, 50, 50]
    center_of_mass: [-75, 0, 0]
    visuals:
      - {shape: box, size: [150, 50, 50], position: [-75, 0, 25], color: [0.7, 0.7, 0.75, 1.0]}
  - joint: theta5
    mass: 0.1
    box: [168, 50, 50]
    center_of_mass: [-84, 0, 0]
    visuals:
      - {shape: box, size: [168, 50, 50], position: [-84, 0, 25], color: [0.5, 0.5, 0.55, 1.0]}
      - {shape: sphere, size: [20], position: [0, 0, 25], color: [0.9, 0.6, 0.1, 1.0]}

base:
  joints: [d1, d2, theta3]
  kind: car_like                      # rear and front wheel: no lateral slip (k = 2)
  steering_joint: delta
  wheelbase: 300
  wheel_radius: 97.5

world_from_frame0:
  translation: [0, 0, 0]
  rotation: !Rpy {deg: [0, 90, 0]}

task:
  kind: planar_posture                # psi_e = theta3 + theta4 + theta5 (delta does not turn the arm)
  end_effector_offset: [0, 0, 0]
