# The authors' grid spec: visit A and B (any order), stay out of D until K
# has been reached, and never touch the wall cells w.
env grid {
  map = """
    ###########
    #A....w...#
    #.....w.B.#
    #..DDDw...#
    #..D......#
    #..D.K..w.#
    #.......w.#
    ###########
  """
}
ap A = region("A")
ap B = region("B")
ap D = region("D")
ap K = region("K")
ap w = region("w")
spec F A & F B & !D U K & G !w
