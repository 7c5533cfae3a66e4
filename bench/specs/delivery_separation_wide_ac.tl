# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_separation_wide_ac.tl`): bench/specs/delivery_separation.tl
# with the drones' collision read on a ramp twice as long: +1 where the
# drones collide (closer than 0.4, as `aerial_collide`), else from −0.1 at
# contact to −1 at a metre of clearance (`aerial_collide_dense` reaches −1
# at half a metre, as the boxes' predicates do). Two drones close at up to
# twice a drone's speed, so the same warning in time needs twice the room.
# The sign is `aerial_collide`'s: the same traces satisfy the spec.
env delivery { relative = true, clearance = true, separation = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob_dense
ap ac = max(aerial_collide, -0.1 - 0.9 * min(dist(agent0.pos, agent1.pos) - 0.4, 1))
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
