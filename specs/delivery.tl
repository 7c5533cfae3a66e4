# The paper's Delivery task: each drone recurrently visits its target and
# the truck (resupply), avoiding obstacles, the arena edge and each other.
# Simulator: dvg_sim::delivery (docs/design.md).
# The reach propositions are the dense ones: they have the sparse ones'
# sign, so a trace satisfies the spec exactly when it does with the sparse
# predicates, and their slope outside tells the critic which way is closer.
env delivery {}
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles
ap oob = oob
ap ac = aerial_collide
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
