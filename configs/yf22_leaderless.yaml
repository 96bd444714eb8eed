# YF-22 longitudinal dynamics (Ding 2015, Section VII) without a leader (Theorem 4).
# Directed graph: a ring 1 -> 2 -> 3 -> 4 -> 5 -> 1 with a chord 1 -> 3, so L has
# complex eigenvalues. omega = 2 rad/s (not given in the paper).
name: yf22-leaderless
description: YF-22 formation, leaderless consensus on a directed graph with complex Laplacian eigenvalues
system:
  A: [[-0.284, -23.096, 2.420, 9.913],
      [0, -4.117, 0.843, 0.272],
      [0, -33.884, -8.263, -19.543],
      [0, 0, 1, 0]]
  B: [[20.168], [0.544], [-39.085], [0]]
  S: [[0, 2.0], [-2.0, 0]]
  F: [[1, 0]]
  states: [V, alpha, q, theta]
  inputs: [i_H]
graph:
  agents: 5
  edges: [[1, 2], [2, 3], [3, 4], [4, 5], [5, 1], [1, 3]]
design:
  mode: leaderless
  K: auto
simulation:
  horizon: 40
  seed: 1
  tolerance: 1.0e-3
