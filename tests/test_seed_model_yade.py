"""Seed model in real YADE: clump mass and inertia from every template; 50 clumps dropped on a plate."""
import json
from pathlib import Path

import pytest
import trimesh

from seeddem import GEOMETRY_DIR
from seeddem.runs.runner import run_scene
from conftest import ROOT, requires_yade

TEMPLATES = sorted((GEOMETRY_DIR / "templates").glob("*.json"))


def test_templates_exist():
    names = {p.stem for p in TEMPLATES}
    assert {"paper1_paper", "paper1_fit8", "paper1_fit4", "paper2_fit8"} <= names, names


@requires_yade
def test_clump_mass_and_inertia_follow_the_mesh(tmp_path):
    r = run_scene("clump_props.py", {"templates": ",".join(str(p) for p in TEMPLATES)}, tmp_path,
                  timeout=300)
    assert r.ok, r.reason
    rows = r.result["clumps"]
    assert len(rows) == len(TEMPLATES)
    for row, path in zip(rows, TEMPLATES):
        # independent reference: 1083 kg/m3 x the volume and principal moments trimesh computes from the STL (mm)
        mesh = trimesh.load(ROOT / json.loads(path.read_text())["mesh"]["source"])
        mass = 1083.0 * mesh.volume * 1e-9
        moments = sorted(1083.0 * mesh.principal_inertia_components * 1e-15)
        assert row["template"] == path.stem
        assert row["mass_kg"] == pytest.approx(mass, rel=0.01), row["template"]
        for got, want in zip(row["inertia_kg_m2"], moments):
            assert got == pytest.approx(want, rel=0.05), row["template"]


@requires_yade
def test_fifty_clumps_come_to_rest_on_the_plate(tmp_path):
    r = run_scene("drop_pile.py", {"n_seeds": 50, "fidelity": "smoke", "seed": 3}, tmp_path,
                  timeout=600)
    assert r.ok, r.reason
    res = r.result
    assert res["n_seeds"] == 50
    assert res["n_on_plate"] == 50 and res["n_lost"] == 0
    assert res["max_speed_m_s"] < 1e-3
