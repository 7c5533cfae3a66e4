# Herding in the layout of the paper's hardware run: the same task, the
# wall as thick as the lab's (0.95). Herder 0 is the slow Go2 quadruped,
# herder 1 the Crazyflie.
# Gates and `unsafe` are read through dense predicates with the sparse
# ones' sign (the same traces satisfy the spec), as `herded` is.
env herding { variant = "hardware" }
ap r0 = gate0_dense
ap r1 = gate1_dense
ap rh = herded
ap c = unsafe_dense
spec F(r0 & F r1) & F G rh & G !c
