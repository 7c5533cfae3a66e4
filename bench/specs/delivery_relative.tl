# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_relative.tl`): the shipped specs/delivery.tl (dense
# predicates, the whole recurrent task) with each drone's vectors to its
# target and to the truck among the signals (`relative = true`), as the
# first-leg diagnostics learnt best with (docs/train.md, "Team tasks").
# Since the run of the shipped spec at the same settings (2.7 % against
# 8.6 % with them) specs/delivery.tl has them too: this file is the shipped
# spec, kept because the records of the runs before name it.
env delivery { relative = true }
ap r1 = ag0_target0_dense
ap r2 = ag1_target1_dense
ap rs1 = ag0_base_dense
ap rs2 = ag1_base_dense
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
