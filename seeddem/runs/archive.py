"""Run archive: finished runs packed into a directory git can carry, and restored into a run catalogue.

    python -m seeddem.runs.archive pack STUDY_DIR [STUDY_DIR ...] --to archive/NAME    (make archive STUDY=... TO=...)
    python -m seeddem.runs.archive restore archive/NAME [...]                          (make restore FROM=archive/NAME)
    python -m seeddem.runs.archive export archive/NAME --study STUDY_DIR --to runs.csv (make archive-export ...)

Why: ``results/`` is not in git, and a long study (paper 1's chain at ``quick``, ~5 CPU-h) outlives a
session, whose machine need not be the next one's. Packing a study's finished runs into ``archive/`` and
committing them lets another checkout, on another machine, resume the study where it stopped.

One archived run is ``archive/NAME/<key>/``: ``run.json`` (the catalogue's record of it: scene, every
determining parameter, tier, seed, template hash, code and YADE versions, wall time, host, when it ran and
which study runs used it) and its result files (``result.json``, the fill ``*_fill.npz`` and the other
files the scene wrote, the run directory's absolute path replaced by ``@RUN@``; logs are left out).

``restore`` recomputes every archived run's key from its parameters with *this* checkout's scene code,
templates and YADE. Only a run whose key is unchanged is restored: its files go to
``results/restored/<key>/`` and the catalogue records it as done (note ``restored from ...``), so any study
that asks for that key reuses it (``seeddem.runs.study``) instead of simulating. A run whose key changed (the
scene code, a template or YADE differs) is not restored, and the report says which component differs.
Failed runs are never archived: a study re-runs them. An unfinished run's last checkpoint is archived as
``archive/NAME/<key>/checkpoint.json`` and ``checkpoint/`` (seeddem/runs/checkpoints.py); ``restore`` puts it
where the next study that asks for that key resumes from it, and packing the run once done drops it.

``export`` writes one archived study's runs as a run table (one row per run: its name, every parameter, the
result's scalar values, ``status``, the ``code_version`` that made it), without restoring anything. That is how
the results of an older code version are re-analysed under today's code (for example ``make pb SOURCE=runs.csv``)
without being mixed into a fit with new runs.
"""
import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

from seeddem import RESULTS_DIR
from seeddem.runs import catalogue as catmod
from seeddem.runs import checkpoints
from seeddem.errors import InputError
from seeddem.io import atomic_write_bytes, atomic_write_json, rewrite_strings

RUN_TOKEN = "@RUN@"
SKIP_FILES = ("yade.log", "key.txt")
# catalogue columns that describe where and when a run was made (the rest is in the key's components)
_ROW_FIELDS = ("key", "scene", "tier", "seed", "template_hash", "code_version", "yade_version", "wall_time_s",
               "host", "runner", "started_at", "finished_at", "attempts")


def _copy_run_files(src, dst, old, new, skip=()):
    """Every file of run directory ``src`` into ``dst`` (logs, key.txt and ``skip`` left out), JSON files
    with the path ``old`` replaced by ``new``; result.json last, so a half-copied run has no result."""
    dst.mkdir(parents=True, exist_ok=True)
    files = sorted((f for f in src.iterdir() if f.is_file() and f.name not in SKIP_FILES + tuple(skip)
                    and not f.name.startswith(".") and not f.name.endswith(".log")),
                   key=lambda f: f.name == "result.json")
    for f in files:
        data = f.read_bytes()
        if f.suffix == ".json":
            try:
                data = (json.dumps(rewrite_strings(json.loads(data), old, new), indent=1, sort_keys=True) + "\n").encode()
            except ValueError:
                pass
        atomic_write_bytes(dst / f.name, data)
    return [f.name for f in files]


def _study_ids(cat, study_dirs):
    """The catalogue's study ids of the given directories (a directory holding studies, like the chain's OUT
    with pb/, steepest/, bbd/, ..., stands for all of them)."""
    known, sids = cat.studies(), []
    for sd in study_dirs:
        sid = str(Path(sd).resolve())
        inside = [k for k in known if k.startswith(sid + os.sep)]
        if sid not in known and not inside:
            raise InputError("study", f"{sd} is not in the catalogue {cat.path} (accepted: a study directory "
                             f"that has run, or one holding such, e.g. one of: {', '.join(known[:5]) or 'none yet'})")
        sids += [sid] if sid in known else inside
    return sids


def done_runs(cat, study_dirs):
    """{key: (catalogue row, [(study, name), ...])} of every done run of the given study directories."""
    out = {}
    for sid in _study_ids(cat, study_dirs):
        for row in cat.study_rows(sid):
            if row["status"] != "done" or not row["result_path"] or not Path(row["result_path"]).exists():
                continue
            out.setdefault(row["key"], (row, []))[1].append((os.path.relpath(sid, RESULTS_DIR.parent), row["name"]))
    return out


def pack(study_dirs, to, catalogue=None, log=sys.stderr):
    """Copy every done run of ``study_dirs`` into ``to/<key>/``; runs already there are kept. The last
    checkpoint of every unfinished run goes there too (seeddem/runs/checkpoints.py), so another checkout resumes
    it. Returns (number packed now, number already in the archive)."""
    cat = catmod.Catalogue(catalogue)
    to = Path(to)
    new = old = 0
    for key, (row, uses) in sorted(done_runs(cat, study_dirs).items()):
        dst = to / key
        if (dst / "run.json").exists():
            rec = json.loads((dst / "run.json").read_text())
            used = sorted({tuple(u) for u in rec.get("used_by", [])} | set(uses))
            if used != [tuple(u) for u in rec.get("used_by", [])]:
                rec["used_by"] = [list(u) for u in used]
                atomic_write_json(dst / "run.json", rec)
            old += 1
            continue
        src = Path(row["result_path"]).parent
        files = _copy_run_files(src, dst, str(src.resolve()), RUN_TOKEN)
        rec = {k: row[k] for k in _ROW_FIELDS}
        rec.update(script=Path(row["script"]).name, params=json.loads(row["params_json"]),
                   used_by=sorted([list(u) for u in uses]), files=files, packed_at=time.time())
        atomic_write_json(dst / "run.json", rec)      # last: a run without run.json is not archived
        checkpoints.drop(dst)                        # done: its checkpoint is no longer needed
        new += 1
    rows = [(os.path.relpath(sid, RESULTS_DIR.parent), row) for sid in _study_ids(cat, study_dirs)
            for row in cat.study_rows(sid)]
    n_ck = checkpoints.pack(rows, to, _ROW_FIELDS)
    if log:
        print(f"archive {to}: {new} run(s) packed, {old} already there"
              + (f", {n_ck} unfinished run(s)' checkpoint(s)" if n_ck else ""), file=log, flush=True)
    return new, old


def _differs(rec, comp):
    why = []
    if rec["code_version"] != comp["code"]:
        why.append(f"scene code {rec['code_version']} -> {comp['code']}")
    if rec["template_hash"] != comp["template"]:
        why.append(f"template {rec['template_hash']} -> {comp['template']}")
    if rec["yade_version"] != comp["yade"]:
        why.append(f"{rec['yade_version']} -> {comp['yade']}")
    return "; ".join(why) or "parameters"


def restore(archives, catalogue=None, dest=None, log=sys.stderr):
    """Enter every archived run whose key this checkout reproduces into the catalogue as done.
    Returns {"restored": [...], "present": [...], "stale": [(key, why), ...]}."""
    cat = catmod.Catalogue(catalogue)
    dest = Path(dest) if dest else RESULTS_DIR / "restored"
    out = {"restored": [], "present": [], "stale": [], "checkpoints": []}
    for arch in archives:
        arch = Path(arch)
        if not arch.is_dir():
            raise InputError("archive", f"{arch} is not a directory (accepted: a directory written by "
                             f"`python -m seeddem.runs.archive pack`, e.g. archive/calibration-quick)")
        for d in sorted(p for p in arch.iterdir() if (p / "run.json").exists()):
            rec = json.loads((d / "run.json").read_text())
            key, comp = catmod.run_key(rec["script"], rec["params"])
            if key != rec["key"]:
                out["stale"].append((rec["key"], _differs(rec, comp)))
                continue
            row = cat.get(key)
            if row and row["status"] == "done" and row["result_path"] and Path(row["result_path"]).exists():
                out["present"].append(key)
                continue
            wd = dest / key
            _copy_run_files(d, wd, RUN_TOKEN, str(wd.resolve()), skip=("run.json",))
            study, name = rec["used_by"][0] if rec.get("used_by") else (str(arch), key)
            cat.register(str(dest.resolve()), key, key, catmod.resolve_script(rec["script"]), rec["params"],
                         comp, wd)
            note = (f"restored from {arch} (made on {rec.get('host')} "
                    f"{time.strftime('%Y-%m-%d %H:%M', time.gmtime(rec.get('finished_at') or 0))} UTC "
                    f"for {study}/{name})")
            cat.mark_done_adopted(key, wd, rec.get("wall_time_s"), note,
                                  made={k: rec.get(k) for k in ("host", "started_at", "finished_at")})
            out["restored"].append(key)
        for rp in sorted(arch.glob(f"*/{checkpoints.RECORD}")):
            if (rp.parent / "run.json").exists():
                continue
            rec = json.loads(rp.read_text())
            key, comp = catmod.run_key(rec["script"], rec["params"])
            ok, why = checkpoints.restore(rp, key)
            if ok:
                out["checkpoints"].append(key)
            elif key != rec["key"]:
                out["stale"].append((rec["key"], "checkpoint: " + _differs(rec, comp)))
    if log:
        print(f"restore: {len(out['restored'])} run(s) restored, {len(out['present'])} already in the catalogue, "
              f"{len(out['stale'])} not restored (this checkout would not make them)"
              + (f"; {len(out['checkpoints'])} unfinished run(s)' checkpoint(s) to results/checkpoints/ (the study "
                 f"that runs them resumes there)" if out["checkpoints"] else ""), file=log, flush=True)
        for key, why in out["stale"]:
            print(f"  not restored {key}: {why}", file=log, flush=True)
    return out


def export(archive_dir, study, to, design=None):
    """The runs of ``archive_dir`` used by study directory ``study`` as a CSV run table at ``to``; returns
    the number of rows. Rows are ordered by run name. ``design``: a factor file whose design-only columns
    (dummy factors, which no scene parameter holds) are added by run label, as the study's design.csv had them."""
    from seeddem.reports import tables
    from seeddem.io import atomic_write_text
    arch = Path(archive_dir)
    if not arch.is_dir():
        raise InputError("archive", f"{archive_dir} is not a directory")
    want = str(study).rstrip("/")
    rows = []
    for rj in sorted(arch.glob("*/run.json")):
        rec = json.loads(rj.read_text())
        names = [n for st, n in rec.get("used_by", []) if str(st).rstrip("/") == want]
        if not names:
            continue
        res_path = rj.parent / "result.json"
        res = json.loads(res_path.read_text()) if res_path.exists() else {}
        scalars = {k: v for k, v in res.items() if isinstance(v, (int, float, str)) and k not in rec["params"]
                   and k not in ("params", "status", "reason")}
        for n in names:
            row = dict(rec["params"], **scalars)       # the run's own name and record win over same-named keys
            row.update(description=n, status="done", reason="", code_version=rec.get("code_version", ""))
            rows.append(dict(description=row.pop("description"), **row))
    if not rows:
        studies = sorted({st for rj in arch.glob("*/run.json") for st, _ in json.loads(rj.read_text()).get("used_by", [])})
        raise InputError("study", f"no run of {archive_dir} is used by {study!r}; its studies: {', '.join(studies)}")
    if design is not None:
        from seeddem.stats import doe
        from seeddem.stats.factors import load_factor_file
        spec = load_factor_file(design)
        d = doe.build_design(spec)
        cols = [(j, f.column) for j, f in enumerate(spec.factors) if f in spec.dummies]
        by_label = {lab: {c: float(d.actual[i, j]) for j, c in cols} for i, lab in enumerate(d.labels)}
        for r in rows:
            if r["description"] not in by_label:
                raise InputError("design", f"run {r['description']!r} is not a run of {design}")
            r.update(by_label[r["description"]])
    rows.sort(key=lambda r: r["description"])
    head = list(dict.fromkeys(k for r in rows for k in r))
    atomic_write_text(Path(to), tables.csv_text(head, [[r.get(k, "") for k in head] for r in rows]))
    return len(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m seeddem.runs.archive", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("pack", help="copy the done runs of study directories into an archive directory")
    p.add_argument("studies", nargs="+", help="study directories (e.g. results/calibration-quick/pb)")
    p.add_argument("--to", required=True, help="archive directory (e.g. archive/calibration-quick)")
    r = sub.add_parser("restore", help="enter an archive's runs into the catalogue where this "
                                       "checkout gives them the same key")
    r.add_argument("archives", nargs="+")
    for s in (p, r):
        s.add_argument("--db", default=None, help="catalogue file (default results/catalogue.sqlite)")
    x = sub.add_parser("export", help="one archived study's runs as a CSV run table (nothing restored)")
    x.add_argument("archive")
    x.add_argument("--study", required=True, help="the study directory the runs were used by "
                                                  "(e.g. results/calibration-quick/pb)")
    x.add_argument("--to", required=True, help="CSV file to write")
    x.add_argument("--design", default=None, help="factor file whose design-only (dummy) columns are added")
    a = ap.parse_args(argv)
    try:
        if a.cmd == "pack":
            pack(a.studies, a.to, a.db)
        elif a.cmd == "export":
            n = export(a.archive, a.study, a.to, a.design)
            print(f"{a.to}: {n} runs of {a.study} from {a.archive}")
        else:
            restore(a.archives, a.db)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
