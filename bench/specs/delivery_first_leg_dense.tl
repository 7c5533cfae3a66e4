# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_first_leg_dense.tl`): bench/specs/delivery_first_leg.tl
# with the shipped spec's dense reach predicate (its sign is the sparse
# one's, its slope points at the target). A diagnostic beside the sparse
# one: outside a loop a reach-avoid node's Value is the best
# min(reach, safety) along the path, so the dense predicate cannot make
# hovering beside the target worth more than entering it.
env delivery {}
ap r1 = ag0_target0_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec F r1 & G !(ac | ob | oob)
