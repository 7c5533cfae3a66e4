# The paper's Delivery task: each drone recurrently visits its target and
# the truck (resupply), avoiding obstacles, the arena edge and each other.
# Simulator: dvg_sim::delivery (docs/design.md).
# Every proposition reads a dense predicate: each has its sparse
# predicate's sign, so a trace satisfies the spec exactly when it does with
# the sparse ones, and its slope tells the critic which way is closer (to a
# target) or safer (from a box, the edge or the other drone).
# The signals beyond the authors' (docs/design.md, "Delivery"): each
# drone's vectors to its target and the truck (`relative`), each agent's
# own view of the boxes (`clearance`), each drone's vector to the other
# and each agent's distance to the edge (`separation`). Seed 0, 20 M
# steps: 2.7 % with none, 8.6 % with `relative`, 15.6 % with `clearance`
# (and gamma 0.99), 27.0 % with all three (docs/train.md, "Team tasks").
env delivery { relative = true, clearance = true, separation = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob_dense
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
