from yade import O
O.run(10, True)
raise RuntimeError('deliberate failure in a scene')
