# Development spec for bench/tasks (`--task herding --spec
# bench/specs/herding_gate0.tl`): the first stage of Herding alone — bring
# the whole herd into gate 0 without anything unsafe — to tell whether the
# herders learn to herd at all at the budget, apart from the rest of the
# chain.
env herding {}
ap r0 = gate0_dense
ap c = unsafe_dense
spec F r0 & G !c
