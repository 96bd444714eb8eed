# N-1 contingency on the paper's graph: which single link failures break consensus?
# cdr-sweep studies/yf22_contingency.yaml -o results/yf22_contingency
name: yf22-contingency
description: every single link of the paper's five-UAV graph removed in turn, designed and simulated
base: ../configs/yf22.yaml
vary:
  failures: each_edge
measure: [design, certificates, simulate]
