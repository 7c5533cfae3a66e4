# Development spec for bench/tasks (`--task herding --spec
# bench/specs/herding_gate0_via_gap.tl`): bench/specs/herding_gate0.tl with a
# waypoint first — the fast herder at the wall's gap — written into the spec,
# so the DVG gets a node whose reach part is that waypoint. Why: the herders
# start right of the wall and the sheep left of it, and a sheep ignores a
# herder across the wall, so until a herder finds the gap every Value of the
# herding stage is flat (the 5 M runs of herding_gate0.tl never got a herder
# through). `g` holds within 0.6 m of the gap centre and falls by 0.1 a
# metre beyond (inside the Values' [-1, 1] across the arena). A trace of
# this spec satisfies herding_gate0.tl's.
env herding {}
ap g = 0.06 - 0.1 * dist(herder1.pos, [0, 2.5])
ap r0 = gate0_dense
ap c = unsafe_dense
spec F(g & F r0) & G !c
