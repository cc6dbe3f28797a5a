"""Parameter input and result output for YADE scene scripts (stdlib + yade only).

A scene reads its parameters once at the top::

    from sceneio import read_params, write_result, fail
    P = read_params('drop_pile')            # dict, validated against scene_params.SCENES['drop_pile']

Parameters come from (in this order):
  * a JSON file given as the first script argument: ``yade -n -x scene.py params.json``;
  * a yade-batch table line (``YADE_BATCH`` set): ``utils.readParamsFromTable`` on the scene's defaults;
  * nothing: the scene's embedded defaults.

``write_result(P, result)`` adds run metadata and writes ``P['output']`` atomically (tmp + rename).
``fail(P, reason)`` records a failed run (status ``failed`` + reason) and exits with status 3, so a
driver sees both the exit status and the reason.
"""
import json
import math
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import scene_params  # noqa: E402  (sibling module; __file__ is /usr/bin/yade inside YADE)

_T0 = time.time()
# wall and CPU time of the earlier processes of a run resumed from a checkpoint (checkpoint.py)
PRIOR = {'wall_s': 0.0, 'cpu_s': 0.0, 'segments': 1}


def elapsed():
    """(wall s, CPU s, processes) of the whole run so far, earlier processes of a resumed run included."""
    return (time.time() - _T0 + PRIOR['wall_s'], time.process_time() + PRIOR['cpu_s'], PRIOR['segments'])


def _from_batch_table(defaults):
    """The columns set on this yade-batch line (values are eval()'d: strings must be quoted).

    Every default is passed as None so that the columns the table sets can be told from the rest;
    fidelity tiers and defaults are then applied by scene_params.validate, exactly as for JSON input."""
    from yade import utils
    utils.readParamsFromTable(noTableOk=True, unknownOk=True, **{k: None for k in defaults})
    from yade.params import table
    return {k: v for k, v in vars(table).items() if not k.startswith('_') and v is not None}


def read_params(scene):
    """Return the validated parameter dict of ``scene`` (see module docstring)."""
    defaults = scene_params.defaults(scene)
    args = [a for a in sys.argv[1:] if not a.startswith('-')]
    if args and args[0].endswith('.json'):
        with open(args[0]) as f:
            given = json.load(f)
        source = args[0]
    elif os.environ.get('YADE_BATCH'):
        given = _from_batch_table(defaults)
        # readParamsFromTable keeps the description column out of the table: it is in O.tags
        from yade import O
        if 'description' in O.tags.keys() and 'description' not in given:
            given['description'] = O.tags['description']
        source = 'yade-batch:' + os.environ['YADE_BATCH']
    else:
        given = {}
        source = 'defaults'
    try:
        P = scene_params.validate(scene, given)
    except scene_params.ParamError as e:
        sys.stderr.write('parameter error: %s\n' % e)
        sys.exit(2)
    if not P.get('output'):
        desc = P.get('description') or 'run'
        P['output'] = os.path.join('results', scene, '%s.json' % desc)
    P['_source'] = source
    P['_scene'] = scene
    return P


def yade_version():
    try:
        import yade.config
        return yade.config.version
    except (ImportError, AttributeError):
        return 'unknown'


def has_nan(obj):
    if isinstance(obj, float):
        return math.isnan(obj) or math.isinf(obj)
    if isinstance(obj, dict):
        return any(has_nan(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(has_nan(v) for v in obj)
    return False


def _atomic_json(path, obj):
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    tmp = os.path.join(d, '.%s.%d.tmp' % (os.path.basename(path), os.getpid()))
    with open(tmp, 'w') as f:
        json.dump(obj, f, indent=1)
        f.write('\n')
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _metadata(P):
    from yade import O
    wall, cpu, segments = elapsed()
    return {
        'scene': P['_scene'],
        'params': {k: v for k, v in P.items() if not k.startswith('_')},
        'param_source': P['_source'],
        'yade_version': yade_version(),
        'threads': int(os.environ.get('OMP_NUM_THREADS', '1')),
        'dt_s': O.dt,
        'steps': O.iter,
        'sim_time_s': O.time,
        'wall_time_s': wall,
        # the process's own CPU time (all threads): a one-core cost less sensitive than wall time to other
        # jobs on the machine; the load average says how busy the machine was (BENCHMARKS.md)
        'cpu_time_s': cpu,
        'processes': segments,        # > 1: resumed from a checkpoint (the times are the sums)
        'peak_rss_mib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        'load_avg_1min': os.getloadavg()[0],
    }


def write_result(P, result):
    """Write the result JSON. A NaN/inf anywhere turns the run into a failed one."""
    out = dict(_metadata(P))
    out.update(result)
    if has_nan(result):
        out = {k: (None if isinstance(v, float) and (math.isnan(v) or math.isinf(v)) else v)
               for k, v in out.items() if not has_nan(v)}
        out['status'] = 'failed'
        out['reason'] = 'nan: the result contains NaN or infinite values'
        _atomic_json(P['output'], out)
        sys.stderr.write('run failed: %s\n' % out['reason'])
        sys.exit(3)
    out['status'] = 'done'
    _atomic_json(P['output'], out)
    return out


_last_progress = [0.0]


def progress(text, every_s=5.0):
    """A progress line on stdout (kept in the run log), at most every ``every_s`` seconds."""
    now = time.time()
    if now - _last_progress[0] >= every_s:
        _last_progress[0] = now
        sys.stdout.write('[%6.0f s] %s\n' % (now - _T0, text))
        sys.stdout.flush()


def fail(P, reason, **extra):
    """Record a failed run and exit with status 3."""
    out = dict(_metadata(P))
    out.update({k: v for k, v in extra.items() if not has_nan(v)})
    out['status'] = 'failed'
    out['reason'] = reason
    _atomic_json(P['output'], out)
    sys.stderr.write('run failed: %s\n' % reason)
    sys.exit(3)
