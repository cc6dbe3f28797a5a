"""A scene's code version (stdlib only): the one definition, used by the run catalogue (seeddem/catalogue.py)
and by a run's checkpoints (checkpoint.py).

The files are the scene script, the ``yade_scripts`` modules it imports, transitively (by static analysis, so an
uncommitted edit counts), and the data files in ``yade_scripts/``. ``scene_params.py`` and ``fidelity.py`` are
left out: their whole effect is the validated parameter dict, which a run's identity holds anyway.
"""
import ast
import glob
import hashlib
import os

HERE = os.path.dirname(os.path.abspath(__file__))
PARAM_ONLY_MODULES = ('scene_params.py', 'fidelity.py')


def _imports(path, seen):
    path = os.path.abspath(path)
    if path in seen or not os.path.exists(path):
        return
    seen.add(path)
    try:
        with open(path) as f:
            tree = ast.parse(f.read())
    except (SyntaxError, UnicodeDecodeError):
        return
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name.split('.')[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module.split('.')[0]]
        for n in names:
            mod = os.path.join(HERE, n + '.py')
            if os.path.exists(mod) and os.path.basename(mod) not in PARAM_ONLY_MODULES:
                _imports(mod, seen)


def code_files(script):
    """The files a scene's code version hashes (absolute paths)."""
    files = set()
    _imports(script, files)
    return files | set(os.path.abspath(f) for f in glob.glob(os.path.join(HERE, '*.json')))


def code_version(script):
    """16 hex digits of the hash of code_files(script), by file name and content."""
    h = hashlib.sha256()
    for f in sorted(code_files(script), key=os.path.basename):
        with open(f, 'rb') as fh:
            h.update(os.path.basename(f).encode() + b'\0' + fh.read() + b'\0')
    return h.hexdigest()[:16]
