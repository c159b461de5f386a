# Cyton Gamma 1500 on a Dynamixel Protocol 1.0 bus (robot.dynamixel.DynamixelConfig).
#
# Nominal values for the arm: IDs 0-6 are the joints in chain order, 7 the gripper;
# 4096 ticks a revolution, tick 2048 = 0 rad, direction +1 on every joint.
# A real arm needs its own zero ticks (one calibrated arm had 2048, 2048, 2066, 2108,
# 2078, 2048, 2048) and its gripper's closed/open ticks: copy this file and edit it.
#
# `models` lists the model numbers accepted on a joint (MX-28 = 29, MX-64 = 310,
# MX-106 = 320). They follow the servo assumed by the URDF's velocity and effort
# limits, so a different servo stops the driver at start-up instead of letting the
# planner use the wrong limits. Velocity limits are the servo's no-load speed at 12 V
# (MX-28 55 rpm, MX-64 63 rpm, MX-106 45 rpm), as in the URDF.
baudrate: 1000000
protocol_version: 1.0
rate_hz: 50.0
joints:
  - {name: shoulder_roll,  id: 0, zero_tick: 2048, sign: 1, models: [310], velocity_limit_rad_s: 6.5973, lower_rad: -2.618,  upper_rad: 2.618}
  - {name: shoulder_pitch, id: 1, zero_tick: 2048, sign: 1, models: [320], velocity_limit_rad_s: 4.7124, lower_rad: -1.8326, upper_rad: 1.8326}
  - {name: shoulder_yaw,   id: 2, zero_tick: 2048, sign: 1, models: [310], velocity_limit_rad_s: 6.5973, lower_rad: -1.8326, upper_rad: 1.8326}
  - {name: elbow_pitch,    id: 3, zero_tick: 2048, sign: 1, models: [310], velocity_limit_rad_s: 6.5973, lower_rad: -1.8326, upper_rad: 1.8326}
  - {name: elbow_yaw,      id: 4, zero_tick: 2048, sign: 1, models: [29],  velocity_limit_rad_s: 5.7596, lower_rad: -1.8326, upper_rad: 1.8326}
  - {name: wrist_pitch,    id: 5, zero_tick: 2048, sign: 1, models: [29],  velocity_limit_rad_s: 5.7596, lower_rad: -1.8326, upper_rad: 1.8326}
  - {name: wrist_roll,     id: 6, zero_tick: 2048, sign: 1, models: [29],  velocity_limit_rad_s: 5.7596, lower_rad: -2.618,  upper_rad: 2.618}
gripper:
  id: 7
  models: [29]
  # Nominal: calibrate on the arm (ticks with the fingers touching, and fully open).
  closed_tick: 2048
  open_tick: 2560
  open_width_m: 0.030
  speed_rad_s: 1.0
  torque_limit_fraction: 0.5
