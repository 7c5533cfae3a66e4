# Delivery in the layout of the paper's hardware run: four ground boxes
# no agent may touch and a no-fly zone in the middle that the drones must
# keep out of, while the truck (the Go2) may drive through it.
# Every proposition reads a dense predicate: each has its sparse
# predicate's sign, so a trace satisfies the spec exactly when it does with
# the sparse ones, and its slope tells the critic which way is closer (to a
# target) or safer (from a box, the edge or the other drone).
# With the signals of specs/delivery.tl (same simulator; a drone's own view
# of the boxes counts the no-fly zone).
env delivery { variant = "hardware", relative = true, clearance = true, separation = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap nf = no_fly_dense
ap oob = oob_dense
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | nf | oob)
