# The transient that c: fastest buys (docs/maths.md, M21): it maximises the exact route's
# asymptotic rate, which on a path is nearly the same at every c, and picks a small c whose
# per-link gains amplify the observer error down the string.  The platoon40 vehicle on
# paths of 10 to 1,000 vehicles, default c against fastest.
# cdr-sweep studies/fastest_amplification.yaml -o results/fastest_amplification
name: fastest-amplification
description: the platoon40 vehicle on paths of 10 to 1000 vehicles, default c against c fastest
base: ../configs/platoon40.yaml
vary:
  graph:
    family: path
    agents: [10, 30, 100, 300, 1000]
  design.c: [auto, fastest]
measure: [design, certificates]
