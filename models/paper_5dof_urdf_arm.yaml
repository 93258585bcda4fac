# The paper's 5-DOF robot (models/paper_5dof.yaml) with its two-link Cyton arm
# given as a URDF file (models/paper_arm_2link.urdf) mounted at the heading frame
# {3} instead of as DH rows 4 and 5. The model is the same; tests/test_model_files.py
# checks it. Base rows, base link, wheels and task as in paper_5dof.yaml.
name: paper_5dof_urdf_arm
length_unit: mm
angle_unit: rad
dh_convention: standard

joints:
  - {name: d1,     type: prismatic, alpha: -pi/2, a: 0,   theta: 0,     d: 0}
  - {name: d2,     type: prismatic, alpha: pi/2,  a: 0,   theta: -pi/2, d: 0}
  - {name: theta3, type: revolute,  alpha: 0,     a: 0,   theta: 0,     d: 237}

links:
  - joint: theta3                     # the Pioneer 3-DX base
    mass: 9.0
    box: [445, 393, 237]
    center_of_mass: [0, 0, -118.5]
    visuals:
      - {shape: box, size: [445, 393, 237], position: [0, 0, -118.5], color: [0.75, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, 221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}
      - {shape: cylinder, size: [97.5, 40], position: [0, -221.5, -139.5], rpy_deg: [90, 0, 0], color: [0.1, 0.1, 0.1, 1.0]}

base:
  joints: [d1, d2, theta3]            # x, y, heading of the floor "manipulator"
  kind: differential_drive            # eq. 12: no lateral slip at the axle midpoint
  wheel_radius: 97.5
  axle_track: 381

world_from_frame0:
  translation: [0, 0, 0]
  rotation: !Rpy {deg: [0, 90, 0]}

task:
  kind: planar_posture                # r = (x_e, y_e, psi_e), psi_e = theta3 + theta4 + theta5
  end_effector_offset: [0, 0, 0]      # the end effector is the origin of frame {5}

arm_model:
  file: package://drake_mm/paper_arm_2link.urdf
  mount_joint: theta3                 # frame {3}, on top of the base
  mount_pose: {translation: [0, 0, 0], rotation: !Rpy {deg: [0, 0, 0]}}
  end_effector_frame: end_effector    # the tip link of the URDF (DH frame {5})
