env grid {
  map = """
    ########
    #a.b.c.#
    #.d.e.f#
    ########
  """
}
ap p0 = region("a")
ap p1 = region("b")
ap p2 = region("c")
ap p3 = region("d")
spec [](p1 & !p2 -> (!p2 W (p0 & !p2))) & GFp3 & (p0 M p1) & (p2 xor p3) & F[1..3] X[2] "p0" & G[0..2] !p1 => 1
