# The paper's Herding task: two herders (one slow, one twice as fast) drive
# three sheep through the gap of a wall, through two gates in order, then
# keep the herd in the pen forever, never touching a sheep, each other, the
# wall or the arena's edge. Simulator: dvg_sim::herding (docs/design.md).
# Gates and `unsafe` are read through dense predicates with the sparse
# ones' sign (the same traces satisfy the spec), as `herded` is.
env herding {}
ap r0 = gate0_dense
ap r1 = gate1_dense
ap rh = herded
ap c = unsafe_dense
spec F(r0 & F r1) & F G rh & G !c
