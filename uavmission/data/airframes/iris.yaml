# 3DR Iris as modelled by PX4's Gazebo-classic SITL.
#
# Frames: body x forward, y left, z up (FLU, as in the Gazebo model); world ENU.
# Every number below is copied from the cited model file; nothing is fitted here.
name: iris
description: >-
  3DR Iris quadrotor, PX4 SITL (Gazebo classic) model: "wide" X quad with
  roll levers 0.20-0.22 m and pitch levers 0.13 m.
sources:
  - "PX4/PX4-SITL_gazebo-classic, models/iris/iris.sdf.jinja (base_link inertial, rotor_N_joint
    poses, libgazebo_motor_model.so plugin parameters, gps0 link)"
# Mass: base_link 1.5 kg + /imu_link 0.015 kg + 4 rotor links x 0.005 kg + gps0 link 0.01 kg.
# The rotor and sensor links' own inertias (1e-5 .. 3e-4 kg m^2) are left out of the
# inertia below (they are < 1% of the base link's and Gazebo adds them about their own axes).
mass: 1.545
mass_parts:
  base_link: 1.5
  imu_link: 0.015
  rotors: 0.02
  gps0: 0.01
inertia: [0.029125, 0.029125, 0.055225]   # base_link ixx, iyy, izz (kg m^2)
motor:
  motor_constant: 5.84e-6           # K in F = K Omega^2 (N s^2 / rad^2)   (2.24)
  moment_constant: 0.06             # C in tau = C F (m)                     (2.24)
  max_speed: 1100.0                 # maxRotVelocity (rad/s)
  time_constant_up: 0.0125          # timeConstantUp (s)
  time_constant_down: 0.025         # timeConstantDown (s)
  rotor_drag_coefficient: 0.000175  # rotorDragCoefficient (N s / m per rad/s)
# Rotor order = PX4 motor order (rotor_0 .. rotor_3). "ccw" = spins counter-clockwise seen
# from above; its reaction moment on the body is about -z.
rotors:
  - {position: [0.13, -0.22, 0.023], direction: ccw}   # rotor_0 front right
  - {position: [-0.13, 0.20, 0.023], direction: ccw}   # rotor_1 back left
  - {position: [0.13, 0.22, 0.023], direction: cw}     # rotor_2 front left
  - {position: [-0.13, -0.20, 0.023], direction: cw}   # rotor_3 back right
