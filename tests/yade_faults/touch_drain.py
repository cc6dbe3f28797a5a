# Not a fault: a run that drains its own study (touches the file named in 'drain_file') and then ends well;
# tests/test_study_yade.py checks that the study starts no run after it.
import json, os, sys
from pathlib import Path
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), '..', '..', 'yade_scripts'))
P = json.load(open(sys.argv[1]))
P.update(_scene='touch_drain', _source=sys.argv[1])
from yade import O
from sceneio import write_result
O.run(10, True)
Path(P['drain_file']).touch()
write_result(P, {'note': 'drained the study'})
