# A 1 -> 1e6 -> 1 N/m stiffness step (issue 9's valid edge case): m = 1 kg, damping ratio 0.3
# (d = 0.6 sqrt(k): 0.6 -> 600 N s/m), beta = 10, 500 Hz, 4 s. Six decades of stiffness in one
# window: the designer's variable is log k there and each condition is taken relative to its own
# scale (docs/designer.md, "Wide windows"). The smooth V4 filter follows the straight (k, d) line,
# on which d stays near 0.6 N s/m, so (30) lets k rise only about e^(1.2 t): 6 N/m at 2.5 s. The
# damping-ratio rule's d = 0.6 sqrt(k) lets the design rise far faster.
name: huge-step
rate_hz: 500
duration_s: 4
beta: 10
axes:
  x:
    mass: 1.0
    stiffness: [[0, 1.0], [1.0, 1.0e6], [2.5, 1.0]]
    damping_ratio: 0.3
