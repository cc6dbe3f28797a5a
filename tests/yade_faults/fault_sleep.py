import time
from yade import O
O.run(10, True)
time.sleep(600)
