# Ding (2015), Section VII (see yf22.yaml), with the coupling gain chosen for speed:
# c: fastest searches c for the largest certified decay rate of the observer errors,
# certified by the exact route (docs/maths.md, M12). The paper's c = 10 is in yf22.yaml.
name: yf22-fastest
description: Ding (2015) Section VII, leader-follower formation of 5 YF-22 UAVs, c chosen for the fastest certified decay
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
  edges: [[1, 2], [3, 2], [5, 3], [2, 4], [4, 5]]
design:
  mode: leader-follower
  leader: 1
  K: auto
  c: fastest
simulation:
  horizon: 40
  seed: 0
  tolerance: 1.0e-3
