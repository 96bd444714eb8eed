# design.c: fastest where the certified rate at the fastest c sits 2e-3 below the numeric
# rate there (tests/test_routes.py): the platoon plant of configs/platoon40.yaml on a
# 3-follower chain whose weights span 1e9.  The fastest c is near 2.7e4, where the block
# of the follower with in-degree 3e4 has norm near 7e9 and the Lyapunov test's rounding
# allowance costs 2e-3 of the rate.  Before the verifier compared numeric with numeric
# (rules.fastest_reached), this design failed its own re-check.
name: fastest-certified-gap
description: platoon plant, chain leader -> 2 -> 3 -> 4 with weights 3e4, 3.3333e-5, 1, c fastest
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
  agents: 4
  edges: [[1, 2, 3.0e4], [2, 3, 3.3333e-5], [3, 4, 1.0]]
design:
  mode: leader-follower
  leader: 1
  c: fastest
