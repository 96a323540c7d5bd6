"""bench twins' arithmetic (the runs themselves are minutes of real time: a benchmark, not a test)."""
import pytest

from wristctl.twins_bench import compare, summarize


def test_summary_counts_failed_runs_and_averages_the_ok_ones():
    runs = [{"status": "ok", "rmse_rad": 0.002, "settling_time_s": 1.9, "peak_force_n": 2.0},
            {"status": "ok", "rmse_rad": 0.004, "settling_time_s": 2.1, "peak_force_n": 2.0},
            {"status": "Error: the device faulted during the run: tick_overrun"}]
    s = summarize(runs)
    assert s["runs"] == 3 and s["ok"] == 2 and s["failed"] == ["Error: the device faulted during the run: tick_overrun"]
    assert s["rmse_rad"] == {"mean": pytest.approx(0.003), "min": 0.002, "max": 0.004}
    assert "steady_state_error_rad" not in s  # no run had it


def test_ratios_are_pil_over_sim():
    sim = summarize([{"status": "ok", "rmse_rad": 0.002, "settling_time_s": 2.0, "peak_force_n": 4.0}])
    pil = summarize([{"status": "ok", "rmse_rad": 0.0022, "settling_time_s": 2.0, "peak_force_n": 3.0}])
    c = compare(sim, pil)
    assert c["rmse_rad_ratio"] == pytest.approx(1.1) and c["settling_time_s_ratio"] == 1.0
    assert c["peak_force_n_ratio"] == pytest.approx(0.75)
    assert compare(sim, summarize([{"status": "no result within 300 s"}])) == {}
