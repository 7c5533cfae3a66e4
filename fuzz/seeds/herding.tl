# The paper's Herding task (Sec. "Hardware Results"): drive the herd through
# the two gates in order, then keep it in the pen forever, without collisions.
# `env herding` declares its signals; its simulator comes with training.
env herding {}
ap r0 = gate0
ap r1 = gate1
ap rh = herded
ap c = unsafe
spec F(r0 & F r1) & F G rh & G !c
