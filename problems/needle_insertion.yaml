# The paper's needle-insertion experiment (Section IV-B; docs/conditions-and-filters.md §6) on the simulated
# KUKA iiwa 14 (vicopt simulate, docs/simulation.md): translational impedance m = 5 kg, damping
# ratio 1, desired stiffness by layer (1000 N/m before the phantom, skin 3500, fat 3000,
# muscle 4000, liver 3000, extraction 3000 N/m), beta = 50, 500 Hz.
#
# The desired profile exists twice:
# - depth-triggered (simulation.trigger: depth): the level switches when the simulated needle
#   actually punctures a layer (environment.layers[*].desired_stiffness_n_per_m), as an online
#   filter in the loop sees it;
# - time-scheduled (the axes below, for vicopt filter/check/solve and `--trigger time`): the same
#   levels at the times the reference is predicted to puncture each layer, from the trajectory and
#   the layer depths (vicopt.sim.scenario.scheduled_breakpoints; regenerate with that function).
name: needle-insertion
rate_hz: 500
duration_s: 35
beta: 50
axes:
  x: {mass: 5, stiffness: [[0, 1000], [9.85, 3500], [10.112, 3000], [11.971, 4000], [14.104, 3000], [23, 3000]], damping_ratio: 1.0}
  y: {mass: 5, stiffness: [[0, 1000], [9.85, 3500], [10.112, 3000], [11.971, 4000], [14.104, 3000], [23, 3000]], damping_ratio: 1.0}
  z: {mass: 5, stiffness: [[0, 1000], [9.85, 3500], [10.112, 3000], [11.971, 4000], [14.104, 3000], [23, 3000]], damping_ratio: 1.0}
robot:
  urdf: robots/iiwa14.urdf
  tool_frame: iiwa_link_ee_kuka
  tool_offset_m: [0, 0, 0.10]      # needle tip 10 cm beyond the flange, along the flange z axis
  q_seed_rad: [0, 0.6, 0, -1.5, 0, 1.0, 0]
environment:
  type: needle
  surface_point_m: [0.55, 0.0, 0.20]
  direction: [0, 0, -1]            # vertical insertion
  velocity_scale_m_s: 0.001
  desired_outside_n_per_m: 1000
  desired_extraction_n_per_m: 3000
  # Plausible silicone-phantom values (not measured): puncture forces of 1-3 N and cutting
  # forces below 1 N, of the order reported for needle insertion into soft tissue (Okamura et
  # al. 2004); tissue stiffness in the paper's order muscle > skin > fat > liver.
  layers:
    - {name: skin,   thickness_m: 0.004, stiffness_n_per_m: 2500, puncture_force_n: 3.0, cutting_force_n: 0.8, friction_n_per_m: 30, desired_stiffness_n_per_m: 3500}
    - {name: fat,    thickness_m: 0.015, stiffness_n_per_m: 800,  puncture_force_n: 1.0, cutting_force_n: 0.3, friction_n_per_m: 10, desired_stiffness_n_per_m: 3000}
    - {name: muscle, thickness_m: 0.015, stiffness_n_per_m: 4000, puncture_force_n: 2.5, cutting_force_n: 1.0, friction_n_per_m: 40, desired_stiffness_n_per_m: 4000}
    - {name: liver,  thickness_m: 0.030, stiffness_n_per_m: 600,  puncture_force_n: 0.8, cutting_force_n: 0.4, friction_n_per_m: 15, desired_stiffness_n_per_m: 3000}
trajectory:
  # depth of the needle tip below the surface [m]: rest 3 cm above, insert to 5.5 cm (2.1 cm into
  # the liver), hold, extract, rest; minimum-jerk between waypoints
  waypoints: [[0, -0.03], [1, -0.03], [21, 0.055], [23, 0.055], [33, -0.03], [35, -0.03]]
simulation:
  method: v4-smooth
  trigger: depth
  storage: v4
  substeps: 2
