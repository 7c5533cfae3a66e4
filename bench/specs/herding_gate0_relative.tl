# Development spec for bench/tasks (`--task herding --spec
# bench/specs/herding_gate0_relative.tl`): bench/specs/herding_gate0.tl
# (the first stage of Herding alone) with each herder's vector to each
# sheep among the signals (`relative = true`), to tell whether the
# herders find the sheep sooner when the networks need not work out the
# differences of absolute positions themselves.
env herding { relative = true }
ap r0 = gate0_dense
ap c = unsafe_dense
spec F r0 & G !c
