# How robust is the design to the disturbance frequency? (S = [[0, w], [-w, 0]])
# cdr-sweep studies/disturbance_frequency.yaml -o results/disturbance_frequency
name: disturbance-frequency
description: the paper's example with the vibration frequency omega from 0.5 to 8 rad/s, at c = 10 and at the default c
base: ../configs/yf22.yaml
vary:
  system.S:
    - [[0, 0.5], [-0.5, 0]]
    - [[0, 1.0], [-1.0, 0]]
    - [[0, 2.0], [-2.0, 0]]
    - [[0, 4.0], [-4.0, 0]]
    - [[0, 8.0], [-8.0, 0]]
  design.c: [10, auto]
measure: [design, certificates, simulate]
