"""The speed benchmark's machinery at toy sizes: what it measures, its worker protocol, its verdicts.
No timing is asserted (this machine is shared); the figures themselves come from benchmarks/run.py."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))

import run as bench_run  # noqa: E402
import speed_bare  # noqa: E402
import speed_common  # noqa: E402
import speed_paper  # noqa: E402
import speed_training  # noqa: E402

TINY = {"hidden": [16, 16], "batch_size": 16}


def test_bare_rates_every_k_in_interleaved_rounds():
    out = speed_bare.bare(ks=[1, 2], hidden=[16, 16], rounds=2, window=0.02, batch_size=16)
    assert set(out["seed_updates_per_s"]) == {"1", "2"}
    for figures in out["seed_updates_per_s"].values():
        assert figures["cpu"] > 0 and figures["wall"] > 0 and figures["cpu_best"] >= figures["cpu"]
    # FLOPs counted per update of K seeds: 2 m n k for every matrix product the update runs
    assert out["flops"]["2"]["per_update"] == 2 * out["flops"]["1"]["per_update"] > 0
    assert out["matmul_peak"]["best"] == max(out["matmul_peak"]["gflop_per_s"].values()) > 0
    assert 0 < out["flops"]["1"]["share_of_peak"] < 2


def test_bare_times_eager_and_fused_in_the_same_rounds():
    out = speed_bare.bare(ks=[1, 2], hidden=[16, 16], rounds=2, window=0.02, batch_size=16,
                          updates=["eager", "fused"])
    assert out["seed_updates_per_s"] is out["by_update"]["eager"]
    for figures in out["by_update"]["fused"].values():
        assert figures["cpu"] > 0 and 0 < figures["share_of_peak"] < 2


def test_report_gives_the_fused_figures_and_their_targets():
    results = _fake_results()
    results["sac K=1 fused"] = {"seed_steps_per_s": {"cpu": 90.0, "wall": 90.0}}
    results["bare 3x256 fp32"] = {
        "seed_updates_per_s": {"8": {"cpu": 50.0, "wall": 50.0, "cpu_best": 50.0}},
        "by_update": {"fused": {"8": {"cpu": 55.0, "share_of_peak": 0.7}}}}
    text, rows = bench_run.report(results, {"cpu": "test", "cores": 2, "torch": "x",
                                            "capability": "x"})
    verdicts = {name: ok for name, _, ok in rows}
    assert verdicts["bare 3x256 K=8 fused >= 85% of peak"] is False
    assert verdicts["SAC K=1 fused >= 1.2x SBX"] is True  # 90 / 70
    assert "K=8: 55.0 (1.10 x eager, 70% of peak)" in text
    assert _verdicts(_fake_results())["SAC K=1 fused >= 1.2x SBX"] is None  # not measured


def test_update_flops_count_the_products_of_one_update():
    player = speed_bare.make_player(1, [16, 16], batch_size=8)
    b, o, a, h = 8, speed_bare.OBS_DIM, speed_bare.ACT_DIM, 16
    actor = o * h + h * h + h * 2 * a  # macs of one row through the actor
    critic = (o + a) * h + h * h  # one critic without its width-one output layer
    expected = 2 * b * (
        actor  # next actions (no grad)
        + 2 * critic  # target twins (no grad)
        + 2 * critic + 2 * critic + 2 * h * h  # twins: forward, weight grads, input grads of layer 2
        + actor + 2 * critic  # actor forward, twins at the new action
        + 2 * (h * h + (o + a) * h)  # twins' input grads down to the action (no weight grads)
        + actor + (h * h + h * 2 * a)  # actor weight grads, input grads of its layers 2 and 3
    )
    assert speed_bare.update_flops(player) == expected


def test_training_clock_covers_only_learning_iterations():
    out = speed_training.sac(quick=True, k=2, overrides={**TINY, "learning_starts": 100,
                                                         "actor_starts": 100})
    # quick: iteration 0 (100 steps x 1 episode) is the warm-up, then one timed iteration
    assert out["env_steps_per_seed"] == 100 and out["updates_per_seed"] == 100
    assert out["seed_steps_per_s"]["cpu"] > 0


def test_side_by_side_alternates_one_episode_windows_per_learner():
    out = speed_training.side_by_side(quick=True, ks=[1, 2], with_sb3=False, rounds=2,
                                      overrides={**TINY, "learning_starts": 100, "actor_starts": 100})
    assert set(out) >= {"sac K=1", "sac K=2"} and "sb3 sac" not in out
    assert all(len(out[n]["windows_cpu"]) == 2 for n in ("sac K=1", "sac K=2"))
    assert out["sac K=2"]["seed_steps_per_s"]["cpu"] > 0


def test_qarl_training_counts_both_phases():
    out = speed_training.qarl(quick=True, k=1, overrides=TINY)
    assert out["env_steps_per_seed"] == 200  # adversary phase + protagonist phase
    assert out["updates_per_seed"] == 200  # one gradient step per env step, in both phases


def test_paper_run_records_memory_every_iteration_and_stops_after_the_steady_part():
    out = speed_paper.paper(quick=True, k=2, buffer_size=120, horizon=60,
                            overrides={**TINY, "learning_starts": 60, "actor_starts": 60})
    series = out["series"]
    assert [s["iteration"] for s in series] == list(range(out["iterations"]))
    assert out["iterations"] == speed_paper.STEADY_FROM + 1
    assert all(s["rss_mib"] > 0 and s["peak_rss_mib"] >= s["rss_mib"] * 0.5 for s in series)
    assert out["seed_updates"] == series[-1]["updates"] > 0
    assert out["updates_after_full"] == series[-1]["updates"] - series[speed_paper.STEADY_FROM - 1]["updates"]
    mid = series[out["mid_iteration"]]
    assert out["updates_late"] == series[-1]["updates"] - mid["updates"]
    assert out["rss_late_growth_kib"] == (series[-1]["rss_mib"] - mid["rss_mib"]) * 1024


def test_worker_prints_its_result_as_the_last_result_line():
    done = subprocess.run([sys.executable, str(BENCH / "speed_overhead.py"), "curriculum", "--quick",
                           "iterations=3"], capture_output=True, text=True, check=True)
    result = speed_common.parse_result(done.stdout)
    assert result["measurement"] == "curriculum" and result["iterations"] == 3
    assert speed_common.parse_result("noise\nRESULT {\"a\": 1}\nRESULT {\"a\": 2}\n") == {"a": 2}
    assert speed_common.parse_result("no result") is None


def _fake_results(sac8=150.0, sb3=60.0, growth=0.0):
    def bare(rates):
        return {"seed_updates_per_s": {k: {"cpu": v, "wall": v, "cpu_best": v} for k, v in rates.items()}}

    def train(rate):
        return {"seed_steps_per_s": {"cpu": rate, "wall": rate}}

    def paper(rate):
        return {"steady_seed_steps_per_s": {"cpu": rate, "wall": rate},
                "steady_seed_updates_per_s": {"cpu": rate / 3, "wall": rate / 3},
                "seed_updates": 50000, "iterations": 31, "buffer_size": 5000, "rss_start_mib": 300,
                "rss_full_mib": 500, "rss_end_mib": 500, "peak_rss_mib": 510,
                "rss_growth_after_full_kib": growth * 48, "rss_growth_kib_per_1000_updates": growth,
                "updates_after_full": 48000,
                "rss_mid_mib": 500, "mid_iteration": 16, "rss_late_growth_kib": growth * 24,
                "updates_late": 24000, "rss_late_growth_kib_per_1000_updates": growth,
                "series": [{"iteration": i, "rss_mib": 500} for i in range(31)]}

    return {
        "bare 2x256 fp32": bare({"1": 100.0, "4": 120.0, "8": 130.0}),
        "bare 2x256 bf16": bare({"1": 60.0, "8": 70.0}),
        "sb3 sac": train(sb3), "sbx sac": train(70.0), "sac K=1": train(80.0), "sac K=8": train(sac8),
        "sac K=8 bf16": train(170.0),
        "paper K=1": paper(180.0), "paper K=8": paper(200.0),
    }


def _verdicts(results):
    _, rows = bench_run.report(results, {"cpu": "test", "cores": 2, "torch": "x", "capability": "x"})
    return {name: ok for name, _, ok in rows}


def test_report_judges_the_targets_from_the_figures():
    verdicts = _verdicts(_fake_results())
    assert verdicts["SAC K=8 >= 2x SB3 (fp32)"] is True  # 150 / 60
    assert verdicts["SAC K=8 >= 1.3x SBX (fp32)"] is True  # 150 / 70
    assert verdicts["SAC K=1 >= 1.5x SB3"] is False  # 80 / 60
    assert verdicts["SAC K=1 >= 1.2x SBX"] is False  # 80 / 70
    assert verdicts["bare update K=1 >= 80% of peak"] is None  # no FLOP count in these figures
    assert verdicts["SAC K=1 >= 85% of bare"] is False  # 80 / 100
    assert verdicts["QARL paper, K=1 >= 1.5x authors"] is True  # 180 / 89
    assert verdicts["QARL paper, K=8 >= 3x authors"] is False  # 200 / 89
    assert verdicts["QARL paper memory flat, K=1"] is True
    assert verdicts["SAC K=8 >= 3x SB3 with bf16"] is False  # 170 / 60
    assert "framework overhead < 5%" not in verdicts  # not measured: no verdict at all
    worse = _verdicts(_fake_results(sac8=110.0, growth=400.0))  # 9.4 MiB in the 2nd half: 1.9%
    assert worse["SAC K=8 >= 2x SB3 (fp32)"] is False
    assert worse["SAC K=8 >= 1.3x SBX (fp32)"] is True  # 110 / 70
    results = _fake_results()
    results["bare 2x256 fp32"]["flops"] = {"1": {"share_of_peak": 0.85}}
    results["bare 2x256 fp32"]["matmul_peak"] = {"best": 50.0}
    assert _verdicts(results)["bare update K=1 >= 80% of peak"] is True
    assert worse["QARL paper memory flat, K=8"] is False


def test_framework_verdict_is_for_a_trial_of_the_papers_length_when_that_was_measured():
    results = _fake_results()
    fw = {"iterations": 3, "episodes_per_phase": 3, "overhead_cpu_s": 3.1, "overhead_share": 0.064,
          "fixed_cpu_s": 3.3, "per_iteration_cpu_s": 0.0, "per_iteration_share": 0.0,
          "paper_length_share": 0.001, "paper_iterations": 200,
          "cli": {"process_cpu_s": 48.0, "trial_loop_wall_s": 42.5},
          "direct": {"process_cpu_s": 44.9, "loop_wall_s": 42.2}}
    assert _verdicts({**results, "framework": fw})["framework overhead < 5%"] is True
    short = {**fw, "fixed_cpu_s": None, "per_iteration_cpu_s": None, "paper_length_share": None}
    assert _verdicts({**results, "framework": short})["framework overhead < 5%"] is False  # 6.4%


def test_report_marks_what_was_not_measured():
    results = _fake_results()
    del results["sb3 sac"]
    results["paper K=8"] = {"failed": True, "error": "boom"}
    verdicts = _verdicts(results)
    assert verdicts["SAC K=1 >= 1.5x SB3"] is None
    assert verdicts["SAC K=1 >= 1.2x SBX"] is False  # SBX was measured
    assert verdicts["QARL paper, K=8 >= 3x authors"] is None


def test_plan_picks_measurements_and_keeps_paper_runs_side_by_side():
    groups = bench_run.plan({"paper", "bare"})
    names = [[job.name for job in group] for group in groups]
    assert names[-1] == ["paper K=1", "paper K=8", "paper K=8 bf16"]
    assert all("sb3" not in n and "sac" not in n for group in names for n in group)
    job = groups[0][0]
    command = job.command(quick=True)
    assert "--quick" in command and any(arg.startswith("ks=") for arg in command)
    assert json.loads(command[-1].split("=", 1)[1]) == job.options[command[-1].split("=")[0]]


def test_without_native_bf16_the_bf16_training_and_paper_runs_are_left_out():
    names = [job.name for group in bench_run.plan({"paper", "bare", "peer"}, bf16=False) for job in group]
    assert "paper K=8 bf16" not in names and "bare 2x256 bf16" in names  # the bare one takes seconds
    side = next(job for group in bench_run.plan({"peer"}, bf16=False) for job in group
                if job.name == "sac side by side")
    assert side.options["bf16_ks"] == [] and side.options["with_sbx"] and side.options["with_sb3"]


def test_missing_stable_baselines3_fails_with_one_clear_line(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import now raises ImportError
    assert bench_run.main(["--only", "peer"]) == 2
    err = capsys.readouterr().err
    assert "Stable-Baselines3 or SBX is not installed" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(SystemExit, match="Stable-Baselines3"):
        speed_common.require_sb3()


def test_missing_sbx_fails_with_the_same_line(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "sbx", None)
    assert bench_run.main(["--only", "peer"]) == 2
    assert "Stable-Baselines3 or SBX is not installed" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="SBX"):
        speed_common.require_sbx()


def test_eval_rate_times_today_and_batched_side_by_side_and_judges_3x():
    import eval_rate

    out = eval_rate.measure_rate(quick=True, ks=[1], widths=[3], episodes=1)
    figures = out["by_k"]["1"]
    assert set(figures) == {"today", "W=3"} and out["horizon"] == 50
    assert figures["W=3"]["env_steps"] == 3 * figures["today"]["env_steps"] > 0
    assert figures["today"]["x_today"] == 1.0 and figures["W=3"]["cpu"] > 0
    results = {"evaluation": {"horizon": 500, "by_k": {"8": {
        "today": {"cpu": 2000.0, "x_today": 1.0}, "W=20": {"cpu": 6400.0, "x_today": 3.2}}}}}
    text, rows = bench_run.report(results, {"cpu": "test", "cores": 2, "torch": "x", "capability": "x"})
    assert {name: ok for name, _, ok in rows}["batched evaluation K=8 >= 3x today"] is True
    assert "K=8: today 2000  W=20 6400 (3.20 x)" in text


def test_study_slice_plans_one_task_of_the_paper_profile_as_reduced():
    import argparse

    import study_slice

    from qarl_bench.suite.resolve import resolve_file

    args = argparse.Namespace(seeds=2, iterations=2, episodes=10, points=2, algorithms=["sac", "qarl"])
    plan = resolve_file(study_slice.SUITE, "paper", overrides=study_slice.slice_overrides(args))
    assert {t.env_id for t in plan.trials} == {"cheetah-run"}
    assert sorted({t.algorithm_label for t in plan.trials}) == ["qarl", "sac"]
    assert len(plan.trials) == 4 and {t.budget.iterations for t in plan.trials} == {2}
    t = plan.trials[0]
    assert t.evaluation.episodes == 10 and t.evaluation.deterministic is False  # the paper's
    assert all(p.points == 2 for p in t.environment.robustness.values())
