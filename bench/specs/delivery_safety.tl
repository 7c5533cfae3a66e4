# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_safety.tl`): Delivery's safety alone, the shipped
# spec's guard `G !(ac | ob | oob)` with nothing to reach. Why: on the
# shipped spec's policies the guard's own policy, flown alone by the
# runtime's safety filter, crashes on 35 % of the evaluation starts at a
# median step of 21 (a drone that only brakes and hovers would not), and
# even the first leg keeps `G !ob` on only 41-67 % of starts. Does a pure
# Avoid node learn to keep three agents safe in this simulator at all?
env delivery { relative = true }
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G !(ac | ob | oob)
