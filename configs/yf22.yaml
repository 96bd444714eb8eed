# Ding (2015), Section VII: five YF-22 UAVs, leader-follower (Theorem 6).
# A already contains the existing feedback i_H = 0.12 q + 0.5 theta, so A is Hurwitz and K = 0.
# The paper does not give the vibration frequency omega; we take omega = 2 rad/s.
name: yf22-formation
description: Ding (2015) Section VII, leader-follower formation of 5 YF-22 UAVs, c = 10 as in the paper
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
  # adjacency rows (paper): [0 0 0 0 0], [1 0 1 0 0], [0 0 0 0 1], [0 1 0 0 0], [0 0 0 1 0]
  edges: [[1, 2], [3, 2], [5, 3], [2, 4], [4, 5]]
design:
  mode: leader-follower
  leader: 1
  K: auto
  c: 10
simulation:
  horizon: 40
  seed: 0
  tolerance: 1.0e-3
