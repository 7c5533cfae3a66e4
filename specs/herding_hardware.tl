# Herding in the layout of the paper's hardware run: the same task, the
# wall as thick as the lab's (0.95). Herder 0 is the slow Go2 quadruped,
# herder 1 the Crazyflie.
# The gates are read through their dense predicates (the sparse ones'
# sign, so the same traces satisfy the spec), as `herded` and `unsafe` are.
env herding { variant = "hardware" }
ap r0 = gate0_dense
ap r1 = gate1_dense
ap rh = herded
ap c = unsafe
spec F(r0 & F r1) & F G rh & G !c
