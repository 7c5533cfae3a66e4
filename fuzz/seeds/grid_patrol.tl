# The authors' recurrence grid spec: reach C, then from some point on patrol
# A and B forever, always keeping to q (everything but the hazard h).
env grid {
  map = """
    ###########
    #A...h...B#
    #....h....#
    #.........#
    #....C....#
    #h.......h#
    ###########
  """
}
ap A = region("A")
ap B = region("B")
ap C = region("C")
ap q = -region("h")
spec F(C & F G((q U (A & q)) & (q U (B & q))))
