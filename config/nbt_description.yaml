# The one geometry, mass and actuator description of the NBT.
# urdf/nbt.urdf is generated from this file (`make urdf`); nbt_model reads it too.
# Lengths in m, masses in kg, angles in rad (REP 103). Sources: thesis Table 3.1 (sizes,
# masses), Table A.1 (link parameters), ch. 10 (joint working ranges), the DX-113 manual [Tri].
#
# Frames. base_link = thesis {1}: body centre at shoulder-axis height, x forward, y left, z up.
# {leg}_shoulder: on the theta1 axis at the shoulder point, base_link's axes.
# Thesis shoulder frames {xx0} (Table 10.1): x down, y backward, z left, origin as above.

kinematics:
  # Table A.1, rows LF1/RF1 (a = 0.1700/2, d = +-0.1088/2).
  front_shoulder_x: 0.0850
  front_shoulder_y: 0.0544
  # Table A.1, rows Hb (d = 0.1700/2 + 0.0360/2) and LR1a/RR1a (a = -+0.0740/2).
  rear_shoulder_x: -0.1030
  rear_shoulder_y: 0.0370
  # Table A.1 rows xx2, xx3, xx4a, xx4b: l1 theta1 axis -> theta2 axis, l2 upper leg,
  # l3 lower leg, l4 knee displacement (forward on front legs, backward on rear legs).
  l1: 0.0110
  l2: 0.0656
  l3: 0.0866
  l4: 0.0110
  # Hip joint theta_H (Table A.1 rows Ha, Hb): axis along -x of {1} through the hip centre.
  hip_x: -0.1030

# Joint working ranges, ch. 10: theta1 within +-pi/2; theta2 pi/4 under the body and pi/2 away
# from it (all legs share the joint axes, so the sign of "away" differs left/right);
# theta3 in [0, pi/2].
joint_limits:
  shoulder_pitch: [-1.5707963267948966, 1.5707963267948966]
  shoulder_roll_left: [-0.7853981633974483, 1.5707963267948966]
  shoulder_roll_right: [-1.5707963267948966, 0.7853981633974483]
  knee: [0.0, 1.5707963267948966]
  # Motor range 5.24 rad (300 deg, ch. 3); hip and neck held at 0 while walking.
  hip: [-0.5, 0.5]
  neck_tilt: [-1.0, 1.0]
  neck_pan: [-1.5, 1.5]
  head_tilt: [-1.0, 1.0]

# Dynamixel DX-113 [Tri]: stall torque 10.2 kgf cm = 1.0 N m at 16 V; no-load speed
# 0.15 s / 60 deg = 6.98 rad/s at 16 V; resolution 0.0061 rad (ch. 3); mass 0.058 kg.
actuator:
  effort_limit: 1.0
  velocity_limit: 6.98
  resolution: 0.0061

# Table 3.1. size = [length (x), width (y), height (z)] in the link's own frame.
links:
  body:
    mass: 0.2900
    size: [0.1700, 0.1088, 0.0464]
    rear_width: 0.0368
  hip:
    mass: 0.1160
    size: [0.0360, 0.0740, 0.0464]
  neck:
    mass: 0.1160
    size: [0.0368, 0.0368, 0.1000]
  head:
    mass: 0.0580
    size: [0.1300, 0.0500, 0.0313]
  upper_leg:
    mass: 0.1160
    size: [0.0368, 0.0368, 0.0755]
  lower_leg:
    mass: 0.0734
    size: [0.0100, 0.0100, 0.0866]

# Foot: a small sphere at the foot point of Table A.1 (the feet are round rubber tubes, ch. 3).
foot:
  radius: 0.0050
  lateral_friction: 0.9

# Body inertia model (app. C: homogeneous parts). "trapezoid_prism": the exact homogeneous
# prism over the trapezoid plan of Table 3.1 (front width size[1], rear width rear_width);
# its centre of mass lies 0.0140 m ahead of the body centre. "box": a homogeneous box of
# `size`, centred. Collision shape: the bounding box of `size` in both cases.
body_inertia_model: trapezoid_prism

# Neck and head placement. Table 3.1 gives sizes and masses only; the placement is NBT's choice,
# made so that the centre of mass of body + hip + neck + head lies at x = 0.0056 m in {1}
# (ch. 11). Head up, looking forward (Fig. 3.3 b). neck_tilt_joint sits on the body's top face
# at base_x; the neck (Table 3.1 "height" 0.1000 m joint centre to joint centre) stands upright
# on it; neck_pan_joint (about the neck axis) and head_tilt_joint are at the neck's top; the
# head-tilt axis is at the head's rear end, so the head's centre is head_offset_x ahead of it.
neck:
  base_x: 0.0423
  base_z: 0.0232
  head_offset_x: 0.0650

# Contact: the feet carry the friction; the body links use the simulator's defaults.
# Friction combines as the product with the floor's coefficient (PyBullet).
contact:
  foot_restitution: 0.0
  foot_spinning_friction: 0.0
  foot_rolling_friction: 0.0

# Standard gravity used by the model and the simulator [m/s^2].
gravity: 9.81
