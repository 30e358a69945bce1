# A desired stiffness that starts at 0 N/m (damping ratio 0.1, so the desired damping starts at 0
# too): 0 -> 22 N/m at 5 s, down to 2 N/m at 12 s; m = 10 kg, beta = 10, 500 Hz, 20 s.
# From k = d = 0, V4's (29) k - ddot >= 0 forbids any rise of d, hence of k = (d / (2 zeta))^2 / m
# with coupled damping: the V4 (and V2, alpha = 0) optimum is k = 0 throughout, which is also what
# the online filters output (docs/designer.md, "Zero stiffness").
name: zero-stiffness
rate_hz: 500
duration_s: 20
beta: 10
axes:
  x:
    mass: 10
    stiffness: [[0, 0], [5, 22], [12, 2]]
    damping_ratio: 0.1
