# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_separation.tl`): bench/specs/delivery_clearance.tl
# with what keeps the agents apart and in the arena among the signals
# (`separation = true`: each drone's vector to the other, each agent's
# dense edge predicate) and the edge read densely (`oob_dense`, positive
# exactly where `oob` holds), as the boxes already are.
env delivery { relative = true, clearance = true, separation = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob_dense
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
