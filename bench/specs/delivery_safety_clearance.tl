# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_safety_clearance.tl`): bench/specs/delivery_safety.tl
# with each agent's own view of the boxes among the signals
# (`clearance = true`: its dense box predicate and the unit vector away
# from the nearest box). The team's `obstacles_dense` says how close the
# most endangered agent is, not which agent nor which way is out; the
# double integrator, where teams of 3 keep off the boxes, gives each
# agent its own clearance. Does Delivery's guard learn with it?
env delivery { relative = true, clearance = true }
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G !(ac | ob | oob)
