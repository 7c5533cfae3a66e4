# A scoped pattern (Dwyer et al.'s "absence after Q until R"): fetch a
# sample at S and bring it to the lab L; once the sample is picked up at S,
# keep out of the hot cells h until the lab is reached. The until inside
# the G is outside the Value Decomposition Rules' shapes: dvgc decomposes it
# into a tableau group, solved exactly and run by the same executive.
env grid {
  map = """
    ##########
    #S...h...#
    #....h.h.#
    #.hh.....#
    #....hh..#
    #.h....hL#
    ##########
  """
}
ap S = region("S")
ap L = region("L")
ap h = region("h")
spec F S & F L & G (S & !L -> (!h W L))
