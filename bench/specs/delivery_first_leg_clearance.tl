# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_first_leg_clearance.tl`):
# bench/specs/delivery_first_leg_relative.tl with each agent's own view
# of the boxes among the signals (`clearance = true`; see
# bench/specs/delivery_safety_clearance.tl). On the first leg two thirds
# of the episodes crash, the drones flying straight at their targets
# through the boxes.
env delivery { relative = true, clearance = true }
ap r1 = ag0_target0_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec F r1 & G !(ac | ob | oob)
