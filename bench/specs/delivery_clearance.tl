# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_clearance.tl`): the shipped specs/delivery.tl with
# each agent's own view of the boxes among the signals (`clearance =
# true`; see bench/specs/delivery_safety_clearance.tl).
env delivery { relative = true, clearance = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
