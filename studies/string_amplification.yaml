# How the observer error's transient grows down a platoon, and what design.string_gain does
# (docs/maths.md, M21): the platoon40 vehicle on predecessor-following paths of 10 to 1,000
# vehicles, at the default c and with every certified per-link gain at most 1.1.
# cdr-sweep studies/string_amplification.yaml -o results/string_amplification
name: string-amplification
description: the platoon40 vehicle on paths of 10 to 1000 vehicles, default c against design.string_gain 1.1
base: ../configs/platoon40.yaml
vary:
  graph:
    family: path
    agents: [10, 30, 100, 300, 1000]
  design.string_gain: [null, 1.1]
measure: [design, certificates]
