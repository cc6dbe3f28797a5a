from yade import O
O.run(10, True)
