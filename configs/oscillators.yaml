# Undamped unit-mass oscillators (x = [position, velocity]) with a constant load plus
# a 3 rad/s vibration on the force input: s = 3, m = 1. A is not Hurwitz, so
# K: auto chooses LQR (Q = I, R = I). Leaderless, directed graph.
name: oscillators
description: Undamped oscillators, constant plus sinusoidal input disturbance, leaderless on a directed graph
system:
  A: [[0, 1], [-1.5, 0]]
  B: [[0], [1]]
  S: [[0, 0, 0], [0, 0, 3.0], [0, -3.0, 0]]
  F: [[1, 1, 0]]
  states: [position, velocity]
  inputs: [force]
graph:
  agents: [a, b, c, d]
  edges: [[a, b], [b, c], [c, d], [d, a], [b, d, 0.5]]
design:
  mode: leaderless
  K: auto
simulation:
  horizon: 40
  seed: 4
  tolerance: 1.0e-3
