description: Ding (2015) Section VII, leader-follower formation of 5 YF-22 UAVs, c
  = 10 as in the paper
design:
  K: lqr
  c: 10
  leader: 1
  mode: leader-follower
graph:
  agents: 5
  edges:
  - - 1
    - 2
  - - 3
    - 2
  - - 5
    - 3
  - - 2
    - 4
  - - 4
    - 5
name: yf22-formation
simulation:
  horizon: 40
  seed: 0
  tolerance: 0.001
system:
  A:
  - - 2.64203
    - -28.9103
    - 3.02922
    - 12.4085
  - - 0.0
    - -2.1559
    - 1.05522
    - 0.340474
  - - 0.0
    - -42.4141
    - -7.34563
    - -24.4628
  - - 0.0
    - 0.0
    - 1.25174
    - 2.99753
  B:
  - - 20.168
  - - 0.544
  - - -39.085
  - - 0
  F:
  - - 1
    - 0
  S:
  - - 0
    - 2.0
  - - -2.0
    - 0
  inputs:
  - i_H
  states:
  - V
  - alpha
  - q
  - theta
