import os, signal
from yade import O
O.run(10, True)
os.kill(os.getpid(), signal.SIGSEGV)
