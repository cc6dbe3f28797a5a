import sys
from yade import O
O.run(10, True)
sys.exit(5)
