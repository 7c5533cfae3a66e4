# Development spec for bench/tasks (`--task herding --spec
# bench/specs/herding_gap.tl`): the waypoint of herding_gate0_via_gap.tl
# alone — the fast herder within 0.6 m of the wall's gap, no herding. Why:
# on the waypoint stage the fast herder never went to the gap, even with
# the successor warm-up making `g` the root's whole reach target, where a
# one-agent reach on the double integrator learns to fly to a point within
# 1 M steps. If this fails too, the obstacle is flying a herder to a point
# in this simulator, not the herding.
env herding {}
ap g = 0.06 - 0.1 * dist(herder1.pos, [0, 2.5])
ap c = unsafe_dense
spec F g & G !c
