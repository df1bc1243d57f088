# Named poses of the Puma 560 + Salisbury hand (rad).
# Arm poses are Corke's (roboticstoolbox Puma560): qz zero angles, qr ready,
# qs stretched, qn nominal.  Each arm pose is used with the hand 'open'.
arm_poses:
  qz: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  qr: [0.0, 1.5707963267948966, -1.5707963267948966, 0.0, 0.0, 0.0]
  qs: [0.0, 0.0, -1.5707963267948966, 0.0, 0.0, 0.0]
  qn: [0.0, 0.7853981633974483, -3.141592653589793, 0.0, 0.7853981633974483, 0.0]
# Hand poses: joints 1..3 of each finger.  'open' splays the fingers outward
# (joint 2 negative bends away from the palm axis) with the distal link bent back
# in, so the fingertips stand clear of a target the hand closes on.
hand_poses:
  open:
    left: [0.0, -0.35, 0.25]
    right: [0.0, -0.35, 0.25]
    thumb: [0.0, -0.35, 0.25]
  straight:
    left: [0.0, 0.0, 0.0]
    right: [0.0, 0.0, 0.0]
    thumb: [0.0, 0.0, 0.0]
