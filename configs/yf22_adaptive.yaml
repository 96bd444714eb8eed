# YF-22 longitudinal dynamics (Ding 2015, Section VII), fully distributed adaptive
# design (Theorem 5) on an undirected graph: a ring of 6 with one chord, each edge
# listed in both directions. No agent needs the connectivity alpha.
name: yf22-adaptive
description: YF-22 formation, adaptive (fully distributed) consensus on an undirected ring with a chord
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
  agents: 6
  edges: [[1, 2], [2, 1], [2, 3], [3, 2], [3, 4], [4, 3], [4, 5], [5, 4],
          [5, 6], [6, 5], [6, 1], [1, 6], [1, 4], [4, 1]]
design:
  mode: adaptive
  K: auto
  c0: 1.0
simulation:
  horizon: 40
  seed: 2
  tolerance: 1.0e-3
