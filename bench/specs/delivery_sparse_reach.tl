# Development spec for bench/tasks (`--task delivery --spec
# bench/specs/delivery_sparse_reach.tl`): Delivery with the authors' sparse
# reach predicates and the dense safety ones. Why try it: in a loop
# member's Bellman operator the running term (1 − γ)·min(r, q) makes
# idling just outside a target worth about the dense predicate's −0.1 at
# its edge, more than entering, whose worth is the next member's Value
# (the discounted average of the dense values on the next legs, below
# −0.1); with sparse reach predicates idling beside a target is worth −1,
# the least (though dwelling inside one, e.g. over the truck, is worth 1:
# docs/design.md, "The discounted loop operator rewards dwelling").
env delivery {}
ap r1 = ag0_target0
ap r2 = ag1_target1
ap rs1 = ag0_base
ap rs2 = ag1_base
ap ob = obstacles_dense
ap oob = oob
ap ac = aerial_collide_dense
spec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)
