# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_first_leg.tl`): Delivery's first leg alone — drone 0
# reaches its (randomly placed) target once, with the same sparse reach
# predicate and dense safety as bench/specs/delivery_sparse_reach.tl. A
# diagnostic: in the loop runs drone 0 reaches its target on 4–8 % of
# episodes; if this reach-avoid task alone is learnt, what fails there is
# the loop, if not, it is reaching a random target 0.3 wide.
env delivery {}
ap r1 = ag0_target0
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec F r1 & G !(ac | ob | oob)
