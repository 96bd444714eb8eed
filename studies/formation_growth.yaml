# How c_min grows with N on formation graphs, by route (the issue's first question).
# cdr-sweep studies/formation_growth.yaml -o results/formation_growth
name: formation-growth
description: the YF-22 plant on seeded formation graphs, 10 to 1000 agents, Lemma 3 against the spectral bound
base: ../configs/yf22.yaml
vary:
  graph:
    family: formation
    agents: [10, 30, 100, 300, 1000]
    seeds: {from: 0, to: 9}
  design.coupling: [lemma3, spectral]
  design.c: [auto]
measure: [design, certificates]
