# The platoon of configs/platoon40.yaml, designed string-stable (docs/maths.md, M21): at its
# default c = 1.1 every link amplifies the observer error by up to 1.44 (numeric peak 31
# down the string); design.string_gain: 1.1 raises c until every certified per-link gain
# is at most 1.1, which the design reports beside the transient bound.
# A platoon of 40 vehicles, each following its predecessor (leader = vehicle 1).
# Vehicle model (third order): position p, speed v, acceleration a with an engine lag
# tau = 0.5 s:  p' = v, v' = a, a' = (u + d - a) / tau.  The disturbance d on the
# throttle is a constant (road grade) plus a sinusoid of 0.5 rad/s (w = [grade, s1, s2],
# d = w1 + w2).  Lbar = I - shift: every eigenvalue is 1, in one Jordan block of size
# 39, so Lemma 3's bound grows with the platoon while 1 / min Re eig(Lbar) = 1
# (docs/maths.md, M12).  decay_rate asks every error and disagreement to decay at
# least like exp(-0.2 t); K comes from LQR on A + 0.2 I.
name: platoon40-string
description: the platoon of platoon40 with every certified per-link gain of the observer error at most 1.1
system:
  A: [[0, 1, 0],
      [0, 0, 1],
      [0, 0, -2]]
  B: [[0], [0], [2]]
  S: [[0, 0, 0],
      [0, 0, 0.5],
      [0, -0.5, 0]]
  F: [[1, 1, 0]]
  states: [p, v, a]
  inputs: [u]
graph:
  agents: 40
  edges: [[1, 2],
         [2, 3],
         [3, 4],
         [4, 5],
         [5, 6],
         [6, 7],
         [7, 8],
         [8, 9],
         [9, 10],
         [10, 11],
         [11, 12],
         [12, 13],
         [13, 14],
         [14, 15],
         [15, 16],
         [16, 17],
         [17, 18],
         [18, 19],
         [19, 20],
         [20, 21],
         [21, 22],
         [22, 23],
         [23, 24],
         [24, 25],
         [25, 26],
         [26, 27],
         [27, 28],
         [28, 29],
         [29, 30],
         [30, 31],
         [31, 32],
         [32, 33],
         [33, 34],
         [34, 35],
         [35, 36],
         [36, 37],
         [37, 38],
         [38, 39],
         [39, 40]]
design:
  mode: leader-follower
  leader: 1
  K: auto
  decay_rate: 0.2
  string_gain: 1.1
simulation:
  horizon: 80
  seed: 0
  tolerance: 1.0e-3
