# Two goals and a wall: reach `a` and `b` in either order, never touch `w`.
env grid {
  map = """
    #########
    #a..w...#
    #...w...#
    #...w..b#
    #.......#
    #########
  """
}
ap a = region("a")
ap b = region("b")
ap w = region("w")
spec F a & F b & G !w
