# Delivery in the layout of the paper's hardware run: four ground boxes
# no agent may touch and a no-fly zone in the middle that the drones must
# keep out of, while the truck (the Go2) may drive through it.
env delivery { variant = "hardware" }
ap r1 = ag0_target0
ap r2 = ag1_target1
ap rs1 = ag0_base
ap rs2 = ag1_base
ap ob = obstacles
ap nf = no_fly
ap oob = oob
ap ac = aerial_collide
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | nf | oob)
