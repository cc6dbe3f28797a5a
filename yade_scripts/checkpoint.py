"""Checkpoint and resume of a long scene run (stdlib + yade only).

A scene run with ``checkpoint_every_sim_s > 0`` saves its whole state at every multiple of that much
simulated time, into ``checkpoint/`` beside its result file:

    checkpoint/state-<k>.bin.gz   the YADE scene (O.save: bodies, clumps, interactions, engines, energies)
    checkpoint/state-<k>.json     the script's own Python state, the run's identity, phase and times
    checkpoint/latest.json        which k is the last complete checkpoint (written last, atomically)

Started again with the same parameters and code (after a kill, a crash, the end of a session), the scene
finds ``latest.json`` and continues from there instead of from zero. A checkpoint of another run (other
parameters, scene code, template or YADE) is set aside, never resumed. A finished run removes its
checkpoints.

Why every checkpoint is also *reloaded* in the running process: ``O.load`` rebuilds the collider's pair
lists, so a loaded scene sums its contact forces in another order than the scene in memory and continues
along a trajectory that differs in the last digits (then chaotically). Reloading what was just saved puts
the uninterrupted run in exactly the state a resumed run starts from, so the two give the same result to
the last digit (tests/test_checkpoint_yade.py). The period is simulated time, not wall-clock time, for the
same reason: the reload points are part of the trajectory, and a wall-clock period would make them, and the
answer, depend on the machine's speed.
"""
import glob
import hashlib
import json
import math
import os
import sys
import time

import code_version
import sceneio
from scene_params import NON_DETERMINING

DIR_NAME = 'checkpoint'


def directory(P):
    return os.path.join(os.path.dirname(os.path.abspath(P['output'])), DIR_NAME)


def _file_hash(h, path):
    try:
        with open(path, 'rb') as f:
            h.update(f.read())
    except OSError:
        h.update(b'missing:' + path.encode())


def identity(P):
    """Hash of what determines the run: its parameters, its scene's code version (code_version.py, as the run
    catalogue has it), the files the parameters name (template, reused fill) and the YADE version."""
    h = hashlib.sha256()
    det = {k: v for k, v in P.items() if k not in NON_DETERMINING and not k.startswith('_')}
    h.update(json.dumps(det, sort_keys=True, default=str).encode())
    h.update(code_version.code_version(sys.argv[0]).encode())
    for k in ('template', 'fill_from'):
        if P.get(k):
            _file_hash(h, P[k])
    h.update(sceneio.yade_version().encode())
    return h.hexdigest()[:24]


def _atomic_text(path, text):
    tmp = path + '.tmp'
    with open(tmp, 'w') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class Checkpoints:
    """The checkpoints of one run. ``state`` (a JSON-able dict) is the script's Python state."""

    def __init__(self, P):
        self.period = float(P.get('checkpoint_every_sim_s') or 0.0)
        self.dir = directory(P)
        self.id = identity(P)
        self.k = 0                 # index of the last checkpoint written or resumed
        self.saved_s = 0.0         # wall time spent saving and reloading, this process
        self.count = 0             # checkpoints written by this process
        self.resumed_from = None

    @property
    def on(self):
        return self.period > 0

    def _pointer(self):
        try:
            with open(os.path.join(self.dir, 'latest.json')) as f:
                return json.load(f)
        except (OSError, ValueError):
            return None

    def resume(self):
        """Load the last checkpoint of this run into O; return its Python state, or None (no checkpoint,
        or one of another run: that one is moved aside to ``checkpoint.stale-<time>``)."""
        if not self.on:
            return None
        ptr = self._pointer()
        if ptr is None:
            return None
        if ptr.get('identity') != self.id:
            aside = self.dir + '.stale-%d' % int(time.time())
            os.replace(self.dir, aside)
            print('checkpoint: %s belongs to another run (parameters, code, template or YADE differ); moved '
                  'to %s, starting afresh' % (self.dir, aside))
            return None
        from yade import O
        base = os.path.join(self.dir, 'state-%06d' % ptr['k'])
        with open(base + '.json') as f:
            state = json.load(f)
        O.load(base + '.bin.gz')
        self.k = ptr['k']
        self.resumed_from = {'k': self.k, 'sim_time_s': O.time, 'phase': ptr.get('phase'),
                             'saved_at': ptr.get('saved_at')}
        print('checkpoint: resumed from %s (t = %.4f s simulated, phase %s)' % (base, O.time, ptr.get('phase')))
        return state['python']

    def due(self):
        """True when O.time has passed the next multiple of the period (deterministic: simulated time)."""
        if not self.on:
            return False
        from yade import O
        return math.floor(O.time / self.period + 1e-9) > self.k

    def save(self, state, phase):
        """Write checkpoint k+1 (scene, then Python state, then the pointer), reload it into O, drop the
        older ones. The caller must re-fetch its references to engines after this (they are new objects)."""
        from yade import O
        t0 = time.time()
        os.makedirs(self.dir, exist_ok=True)
        k = max(self.k + 1, int(math.floor(O.time / self.period + 1e-9)))
        base = os.path.join(self.dir, 'state-%06d' % k)
        O.save(base + '.tmp.bin.gz')
        os.replace(base + '.tmp.bin.gz', base + '.bin.gz')
        meta = {'identity': self.id, 'k': k, 'phase': phase, 'sim_time_s': O.time, 'iter': O.iter,
                'saved_at': time.time(), 'scene_file': os.path.basename(base + '.bin.gz')}
        _atomic_text(base + '.json', json.dumps(dict(meta, python=state)))
        _atomic_text(os.path.join(self.dir, 'latest.json'), json.dumps(meta, indent=1))
        for old in glob.glob(os.path.join(self.dir, 'state-*')):
            if not os.path.basename(old).startswith('state-%06d.' % k):
                os.remove(old)
        O.load(base + '.bin.gz')          # the same state a resumed run starts from (module docstring)
        self.k = k
        self.count += 1
        self.saved_s += time.time() - t0
        sys.stdout.write('checkpoint %d: t = %.4f s simulated, phase %s (%.1f s to save and reload)\n'
                         % (k, O.time, phase, time.time() - t0))
        sys.stdout.flush()

    def finish(self):
        """The run is done: its checkpoints are no longer needed."""
        if os.path.isdir(self.dir):
            for f in glob.glob(os.path.join(self.dir, '*')):
                os.remove(f)
            os.rmdir(self.dir)

    def describe(self):
        return {'every_sim_s': self.period, 'written': self.count, 'save_reload_wall_s': self.saved_s,
                'last': self.k, 'resumed_from': self.resumed_from}
