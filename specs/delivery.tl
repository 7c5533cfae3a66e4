# The paper's Delivery task: each drone recurrently visits its target and
# the truck (resupply), avoiding obstacles, the arena edge and each other.
# Simulator: dvg_sim::delivery (docs/design.md).
env delivery {}
ap r1 = ag0_target0
ap r2 = ag1_target1
ap rs1 = ag0_base
ap rs2 = ag1_base
ap ob = obstacles
ap oob = oob
ap ac = aerial_collide
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
