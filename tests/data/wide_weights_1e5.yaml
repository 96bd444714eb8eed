# The paper's plant (configs/yf22.yaml) on a chain leader -> 2 -> 3 -> 4 with weights 1e5,
# 1e-5, 1 (tests/test_exact.py, tests/test_design.py): the weights span 1e10, so at the
# top of the exact grid (c = 1e7) the block of |lambda| = 1e5 has norm 1e13 and its
# rounding bound (2.4) exceeds its true abscissa (-0.43349, 60 digits).  c: fastest
# was refused as "not Hurwitz even at the top of the grid"; each block is now judged on
# its own scale and, where rounding cannot decide, by a Lyapunov matrix.
name: wide-weights-1e5
description: YF-22 plant, chain with weights 1e5, 1e-5, 1, c fastest
system:
  A: [[-0.284, -23.096, 2.420, 9.913],
      [0, -4.117, 0.843, 0.272],
      [0, -33.884, -8.263, -19.543],
      [0, 0, 1, 0]]
  B: [[20.168], [0.544], [-39.085], [0]]
  S: [[0, 2.0], [-2.0, 0]]
  F: [[1, 0]]
graph:
  agents: 4
  edges: [[1, 2, 1.0e5], [2, 3, 1.0e-5], [3, 4, 1.0]]
design:
  mode: leader-follower
  leader: 1
  c: fastest
