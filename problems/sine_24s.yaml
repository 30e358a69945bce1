# A continuously varying desired profile (issue 9): k(t) = 105 - 95 cos(2 pi t / 4 s) between
# 10 and 200 N/m, d affine in k (d = 8 + 0.18 k), read from a 100 Hz CSV and interpolated
# linearly onto the 1 kHz controller grid. The CSV is written by problems/make_sine_profile.py.
name: sine-24s
rate_hz: 1000
duration_s: 24
beta: 100
axes:
  x:
    mass: 5
    stiffness: {csv: sine_24s.csv, column: k, interpolation: linear}
    damping: {csv: sine_24s.csv, column: d, interpolation: linear}
