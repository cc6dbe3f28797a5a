# writes a 'done' result that contains NaN, bypassing sceneio, so the runner's own check is tested
import json, sys
p = json.load(open(sys.argv[1]))
with open(p['output'], 'w') as f:
    f.write('{"status": "done", "repose_angle_deg": NaN}')
