"""make bench: argument checks and the median table (the runs themselves are YADE's; see BENCHMARKS.md)."""
import pytest

from seeddem.bench import scenes as bench


def test_median_row_takes_medians_of_numbers_and_skips_missing():
    rows = [{"wall_s": 3.0, "share": None}, {"wall_s": 1.0, "share": None}, {"wall_s": 2.0, "share": None}]
    assert bench.median_row(rows) == {"wall_s": 2.0, "share": None}


@pytest.mark.parametrize("argv, field", [
    (["--scenes", "lfit"], "scenes"), (["--tiers", "fast"], "tiers"), (["--threads", "two"], "threads"),
    (["--threads", "0"], "threads"), (["--repeats", "0"], "repeats")])
def test_bad_arguments_name_the_field_and_exit_2(argv, field, capsys):
    assert bench.main(argv) == 2
    assert field in capsys.readouterr().err


def test_metrics_from_a_lift_result_shaped_dict():
    """A hand-written result dict shaped like cylinder_lift's output (a test double of one run)."""
    r = {"scene": "cylinder_lift", "wall_time_s": 10.0, "cpu_time_s": 9.5, "steps": 5000, "steps_per_s": 520.0,
         "n_seeds_in": 250, "n_spheres_per_seed": 4, "timing": {"outside_engine_share": 0.04, "python_share": 0.03},
         "peak_rss_mib": 250.0, "load_avg_1min": 1.0, "dt_s": 1e-5, "sim_time_s": 0.05}
    m = bench.metrics(r, threads=1)
    assert m["clump_steps_per_s"] == pytest.approx(520.0 * 250)
    assert m["sphere_steps_per_s"] == pytest.approx(520.0 * 1000)
    assert m["outside_engine_share"] == 0.04
