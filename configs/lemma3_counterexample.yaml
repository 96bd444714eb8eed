# docs/maths.md, M5: a 6-agent digraph with a spanning tree rooted at agent 1 on which
# Lemma 3's recipe P = diag(Lbar^-1 1)^-1 fails (r0 = -0.0813). The toolkit falls
# back to P = diag(Lbar^-T 1) (r0 = 1.575, c_min = 17.35) and reports both.
name: lemma3-counterexample
description: Leader-follower YF-22 formation on the Lemma 3 counterexample graph (docs/maths.md, M5)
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
  edges: [[1, 2], [2, 3], [2, 5], [3, 2], [3, 4], [3, 5], [3, 6], [6, 2], [6, 5]]
design:
  mode: leader-follower
  leader: 1
  K: auto
simulation:
  horizon: 40
  seed: 3
  tolerance: 1.0e-3
