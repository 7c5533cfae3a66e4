# Development spec: bench/specs/delivery_first_leg_relative.tl without its
# safety obligation — drone 0 reaches its target once, nothing else. A
# crash still ends the episode (the simulator's rule) but costs only the
# reach value where it happens. A diagnostic beside the first-leg runs:
# `dvgc train bench/specs/delivery_first_leg_no_safety.tl --config
# bench/configs/loop_transition05_shared_bound_20m.toml --seed 0 --steps
# 2000000 --out DIR` (docs/train.md, "Delivery's first leg alone").
env delivery { relative = true }
ap r1 = ag0_target0_dense
spec F r1
