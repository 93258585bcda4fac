# A PUMA 560 arm (6 revolute joints, standard DH) on the paper's Pioneer 3-DX
# differential-drive base, with a 6-D pose task (position and orientation).
#
# Sources, per parameter:
#  - Base rows d1, d2, theta3 and the base body (mass 9 kg, 445 x 393 x 237 mm
#    box, axle midpoint, wheels): models/paper_5dof.yaml, i.e. Salazar-Silva et
#    al., "Wheeled mobile manipulator modeling for task space control",
#    Tables 1 and 2 (see that file for the assumptions it makes).
#  - Arm DH rows j1..j6 (alpha, a, d; theta offsets 0): the standard-DH PUMA 560
#    of P. Corke's Robotics Toolbox, `mdl_puma560` / `p560`
#    (a2 = 0.4318 m, a3 = 0.0203 m, d3 = 0.15005 m, d4 = 0.4318 m,
#    alpha = [pi/2, 0, -pi/2, pi/2, -pi/2, 0]), which follows
#    B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and
#    inertial parameters of the PUMA 560 arm", IEEE ICRA 1986, pp. 510-518.
#  - Arm link masses, centres of mass (in each link's DH frame) and principal
#    inertias about the centre of mass (kg m^2, products of inertia 0): the
#    same toolbox model (`p560` link properties m, r, I), from Armstrong et al.
#    1986 Tables; the same numbers as tests/test_dh_conventions.py, with its
#    two changes:
#      * link 1 has mass 1 kg (the toolbox gives it 0 kg and only Izz = 0.35;
#        on a fixed base link 1's mass never matters, on a mobile base every
#        body after the heading needs mass); its Ixx = 0.05, Iyy = 0.35 are
#        nominal values completing a physically valid inertia (the toolbox
#        Iyy = 0.35 about link 1's z1, which is joint 1's axis after
#        alpha1 = pi/2 -- the only moment that matters for joint 1);
#      * link 3 Izz raised from 0.0125 to 0.0205: the published moments
#        (0.066, 0.086, 0.0125) violate the triangle inequality
#        Ixx + Izz >= Iyy, which Drake's physical-validity check enforces.
#  - Motor rotor inertias, gear ratios and friction of `p560` are not modelled
#    (this toolkit's model is rigid bodies only).
#  - Assumptions (not from a source): the PUMA shoulder (DH frame {0} of the
#    toolbox model, joint 1's axis vertical) sits at frame {3}, the top centre
#    of the base box, i.e. 237 mm above the floor; the pedestal is omitted. A
#    real PUMA (about 54 kg with its pedestal) is far beyond a Pioneer 3-DX's
#    payload and would tip it over: this is a modelling exercise with wheels
#    that never slip or lift. The end effector is 50 mm along z6 from the
#    wrist centre (a nominal tool flange; the toolbox model has no tool).
#  - Gravity acts on the arm (the shoulder and elbow lift it), so g(q) != 0.
name: puma560_diffdrive
length_unit: mm
angle_unit: rad
dh_convention: standard

joints:
  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0,     theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: pi/2,  a: 0,     theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: 0,     a: 0,     theta: 0,     d: 237}
  - {name: j1,     type: revolute,  alpha: pi/2,  a: 0,     theta: 0,     d: 0}
  - {name: j2,     type: revolute,  alpha: 0,     a: 431.8, theta: 0,     d: 0}
  - {name: j3,     type: revolute,  alpha: -pi/2, a: 20.3,  theta: 0,     d: 150.05}
  - {name: j4,     type: revolute,  alpha: pi/2,  a: 0,     theta: 0,     d: 431.8}
  - {name: j5,     type: revolute,  alpha: -pi/2, a: 0,     theta: 0,     d: 0}
  - {name: j6,     type: revolute,  alpha: 0,     a: 0,     theta: 0,     d: 0}

links:
  - joint: theta3                     # the Pioneer 3-DX base (paper Table 2, row 3)
    mass: 9.0
    box: [445, 393, 237]
    center_of_mass: [0, 0, -118.5]
    visuals:
      - {shape: box, size: [445, 393, 237], position: [0, 0, -118.5], color: [0.75, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, 221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, -221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
  - joint: j1                         # waist (toolbox: m = 0, Izz = 0.35; see the header)
    mass: 1.0
    inertia: [0.05, 0.35, 0.35, 0, 0, 0]
    center_of_mass: [0, 0, 0]
    visuals:
      - {shape: cylinder, size: [80, 160], position: [0, 0, 0], rpy_deg: [90, 0, 0], color: [0.8, 0.8, 0.8, 1.0]}
  - joint: j2                         # upper arm
    mass: 17.4
    inertia: [0.13, 0.524, 0.539, 0, 0, 0]
    center_of_mass: [-363.8, 6, 227.5]
    visuals:
      - {shape: box, size: [431.8, 80, 80], position: [-215.9, 0, 150.05], color: [0.8, 0.8, 0.8, 1.0]}
  - joint: j3                         # forearm (Izz raised, see the header)
    mass: 4.8
    inertia: [0.066, 0.086, 0.0205, 0, 0, 0]
    center_of_mass: [-20.3, -14.1, 70]
    visuals:
      - {shape: box, size: [60, 60, 431.8], position: [0, 0, 215.9], color: [0.7, 0.7, 0.75, 1.0]}
  - joint: j4                         # wrist
    mass: 0.82
    inertia: [1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0]
    center_of_mass: [0, 19, 0]
  - joint: j5
    mass: 0.34
    inertia: [0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0]
    center_of_mass: [0, 0, 0]
    visuals:
      - {shape: sphere, size: [40], position: [0, 0, 0], color: [0.5, 0.5, 0.55, 1.0]}
  - joint: j6                         # flange
    mass: 0.09
    inertia: [0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0]
    center_of_mass: [0, 0, 32]
    visuals:
      - {shape: cylinder, size: [20, 50], position: [0, 0, 25], color: [0.9, 0.6, 0.1, 1.0]}

base:
  joints: [d1, d2, theta3]            # x, y, heading of the floor "manipulator"
  kind: differential_drive            # eq. 12: no lateral slip at the axle midpoint
  wheel_radius: 97.5
  axle_track: 381

world_from_frame0:
  translation: [0, 0, 0]
  rotation: !Rpy {deg: [0, 90, 0]}

task:
  kind: pose                          # r = (x, y, z, roll, pitch, yaw) of the end-effector frame
  end_effector_offset: [0, 0, 50]     # 50 mm along z6 from the wrist centre (nominal tool)
