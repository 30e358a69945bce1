# The paper's Section IV-A axis (m = 10 kg, 2 -> 22 -> 2 N/m, zeta = 0.1, beta = 10, 500 Hz) in a
# 1-D loop with contact: the reference 10 sin(0.1 t) m drives the end effector into a wall at
# p = 6 m (k_e = 20 N/m, unilateral) while the stiffness is high, an operator pulls with 2 N
# from t = 20 s to 30 s, and the energy tank is capped hard at T_max = 2 J.
name: contact-1d
rate_hz: 500
duration_s: 60
beta: 10
axes:
  x:
    mass: 10
    stiffness: [[0, 2], [5.001, 22], [40.001, 2]]
    damping_ratio: 0.1
loop1d:
  reference: {sine: {amplitude_m: 10, omega_rad_s: 0.1}}
  force: [[0, 0], [20, -2.0], [30, 0]]
  environment: {stiffness_n_per_m: 20, position_m: 6.0, contact: unilateral}
  tank: {initial_energy_j: 1.0, threshold_j: 0.01, max_energy_j: 2.0, hard_cap: true}
