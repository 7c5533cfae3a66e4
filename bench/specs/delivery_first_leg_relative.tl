# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_first_leg_relative.tl`): bench/specs/delivery_first_leg_dense.tl
# with each drone's vectors to its target and to the truck among the
# signals (`relative = true`). A diagnostic beside it: does the first leg
# learn faster when the networks need not work out the differences of
# absolute positions themselves?
env delivery { relative = true }
ap r1 = ag0_target0_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec F r1 & G !(ac | ob | oob)
