# The paper's Delivery task: each drone recurrently visits its target and
# the truck (resupply), avoiding obstacles, the arena edge and each other.
# Simulator: dvg_sim::delivery (docs/design.md).
# Every proposition but `oob` reads a dense predicate: each has its sparse
# predicate's sign, so a trace satisfies the spec exactly when it does with
# the sparse ones, and its slope tells the critic which way is closer (to a
# target) or safer (from a box or the other drone).
# `relative = true` adds each drone's vectors to its target and to the
# truck to the signals: the networks learn the legs better with them (seed
# 0, 20 M steps: 8.6 % against 2.7 % without; docs/train.md, "Team tasks").
env delivery { relative = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
