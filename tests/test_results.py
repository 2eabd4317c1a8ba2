"""The reproduction's counting: intervals of shares, the first generation to reach a fitness,
and results.md saying where ours differs from the paper."""

import pytest

from sagabot.evolution.results import (
    FITNESS_LEVEL,
    first_reaching,
    markdown,
    share_interval,
    summarise,
)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    # Wilson's interval, from its closed form worked by hand: 8 of 8, 4 of 8, 0 of 8, 1 of 4.
    [(8, 8, 0.6756, 1.0), (4, 8, 0.2152, 0.7848), (0, 8, 0.0, 0.3244), (1, 4, 0.0456, 0.6994)],
)
def test_share_interval_is_wilsons(k, n, low, high):
    assert share_interval(k, n) == pytest.approx((low, high), abs=1e-4)


def test_first_reaching_reads_the_run_s_generations(tmp_path):
    rows = ["population,generation,best,mean", "0,0,1.5,0.1", "0,1,49.9,3", "0,2,50,4", "0,3,70,5"]
    (tmp_path / "generations.csv").write_text("\n".join(rows) + "\n")
    assert first_reaching(tmp_path) == 2
    assert first_reaching(tmp_path, 80.0) is None


def scored_run(name, mean, reached, generations=100):
    heights = [{"wall_height": h, "worst": mean, "mean": mean} for h in (5.0, 10.0, 15.0, 20.0)]
    return {
        "run": f"out/{name}",
        "evolved_fitness": 60.0,
        "generation": generations - 1,
        "generations": generations,
        "reached_level_at": reached,
        "worst": mean - 10,
        "mean": mean,
        "best_trial": mean + 5,
        "tactile_change": 0.0,
        "tactile_change_ci95": [-0.1, 0.1],
        "generalisation": heights,
    }


def test_results_say_where_ours_differs_and_what_an_ablation_changed():
    scored = {
        "fixed": [scored_run(f"p{k}", 70.0, 30 + k) for k in range(8)],
        "varying": [scored_run(f"p{k}", 70.0 if k < 4 else 10.0, None) for k in range(8)],
        "ablations/gain-1": [scored_run("p0", 10.0, None, 60), scored_run("p1", 70.0, 55, 60)],
    }
    summary = summarise(scored, oracle=80.0)
    fixed, varying = summary["fixed"], summary["varying"]
    assert (fixed["near_optimal"], varying["near_optimal"]) == (8, 4)
    assert fixed["reached_level_by"] == 8 and varying["reached_level_by"] == 0
    assert fixed["reached_level_at"]["median"] == 33.5
    assert summary["ablations"]["gain-1"]["reached_level_by"] == 1
    text = markdown(summary, scored, 32, {"gain-1": {"network.excitatory_weight": 1.0}})
    # All 8 of 8 excludes the paper's half; 4 of 8 does not.
    assert "- fixed height: 8 of 8 populations near-optimal, more than" in text
    assert "- varying heights:" not in text
    assert (
        f"- gain-1 (network.excitatory_weight = 1.0, fixed experiment): 1 of 2 (9% to 91%) "
        f"populations reached fitness {FITNESS_LEVEL:g} by generation 60, against 8 of 8 "
        "(68% to 100%)"
    ) in text
    assert (
        "| none (fixed) | fixed | defaults | 100 | 8 of 8 (68% to 100%) | 34 (30 to 37) |" in text
    )
    # 1 of 2 against 8 of 8 is no difference Fisher's test can tell; the lengths differ.
    assert "No difference from the fixed experiment that the tests can tell" in text
    assert "Its runs are 60 generations long against 100" in text


def test_results_say_when_generalisation_differs_from_the_paper():
    """The paper: one of two fixed-height controllers (C2) held at every height from 5 to 40,
    and the varying-height ones were height-invariant."""

    def dropping(name):  # fine from 10 up, lost below it
        run = scored_run(name, 70.0, 40)
        run["generalisation"][:1] = [{"wall_height": 5.0, "worst": 0, "mean": 5}]
        return run

    scored = {
        "fixed": [dropping(f"p{k}") for k in range(8)],
        "varying": [scored_run("p0", 70.0, 40)] + [dropping(f"p{k}") for k in range(1, 8)],
    }
    summary = summarise(scored, oracle=80.0)
    assert summary["fixed"]["holds_from_5"] == 0
    assert summary["varying"]["holds_from_5"] == 1
    assert summary["varying"]["holds_down_to"] == [5.0] + [10.0] * 7
    text = markdown(summary, scored, 32, {})
    assert (
        "- fixed height: none of the 8 best controllers holds at every height from 5 to 40" in text
    )
    assert "- varying heights: 1 of 8 (2% to 47%) best controllers hold at every height" in text
    # They hold down to 10: not the C1 the paper describes; no C2; the varying ones not all.
    assert 'reduced below 15": not reproduced' in text
    assert "C2, evolved at 15 alone, works at every height from 5 to 40: not reproduced" in text
    assert "height-invariant: not reproduced. 1 of 8" in text
    scored["varying"] = [scored_run(f"p{k}", 70.0, 40) for k in range(8)]
    scored["fixed"][0] = scored_run("p0", 70.0, 40)  # a C2: every height from 5
    text = markdown(summarise(scored, oracle=80.0), scored, 32, {})
    assert "best controllers hold at every height" not in text
    assert "C2, evolved at 15 alone, works at every height from 5 to 40: reproduced" in text
    assert "height-invariant: reproduced. 8 of 8" in text


def test_a_controller_holds_down_to_the_lowest_height_of_an_unbroken_run():
    """holds_down_to: every height from it up to 40 at least 80% of the mean at 15; a dip
    anywhere above breaks the run; a controller that scores little at 15 holds nowhere."""
    from sagabot.evolution.analysis.generalisation import holds_down_to
    from sagabot.evolution.results import held_down_to

    def curve(means):
        return [{"wall_height": h, "worst": m, "mean": m} for h, m in means.items()]

    flat_from_7_5 = curve({5.0: 9.0, 6.0: 40.0, 7.5: 65.0, 10.0: 66.0, 15.0: 66.0, 40.0: 66.0})
    assert holds_down_to(flat_from_7_5) == 7.5
    c1_like = curve({5.0: 0.0, 12.5: 60.0, 15.0: 72.0, 17.5: 60.0, 20.0: 50.0, 40.0: 50.0})
    assert holds_down_to(c1_like) is None  # 50 at 40 is under 80% of 72
    dip = curve({5.0: 70.0, 10.0: 20.0, 15.0: 70.0, 40.0: 70.0})
    assert holds_down_to(dip) == 15.0
    assert held_down_to(curve({5.0: 20.0, 15.0: 20.0, 40.0: 20.0}), threshold=65.0) is None
    assert held_down_to(curve({5.0: 60.0, 15.0: 66.0, 40.0: 66.0}), threshold=65.0) == 5.0


def test_an_ablation_is_tested_against_its_own_experiment():
    """A varying-height ablation is counted against the varying experiment, and a difference is
    said to be supported only where its test's p is below 0.05, for runs of the same length."""
    from sagabot.evolution.ablations import Ablation
    from sagabot.evolution.results import ablation_tests

    def flat(name, mean):  # the same E at every height: holds down to 5
        return scored_run(name, mean, 30)

    scored = {
        "fixed": [scored_run(f"p{k}", 70.0, 30) for k in range(8)],
        "varying": [scored_run(f"p{k}", 10.0, None) for k in range(8)],
        "ablations/narrow": [flat(f"p{k}", 70.0) for k in range(8)],
    }
    summary = summarise(scored, oracle=80.0)
    narrow = Ablation("varying", {"genotype.max_accept_degrees": 60.0}, "experiment")
    tests = ablation_tests(summary["ablations"]["narrow"], summary["varying"])
    assert tests["near_optimal"] == pytest.approx(2 / 12870)  # 8 of 8 against 0 of 8
    assert tests["mean_over_heights"] == pytest.approx(2 / 12870)  # every value above
    # Every narrow best holds down to 5; no varying one works at 15, so none holds anywhere.
    assert tests["holds_down_to"] == pytest.approx(2 / 12870)
    text = markdown(summary, scored, 32, {"narrow": narrow.settings()})
    assert "| narrow | varying | genotype.max_accept_degrees = 60.0 | 100 |" in text
    assert "the median height held down to 5 against none (p = 0.000)" in text
    assert (
        "A difference the tests support: fitness 50 by generation 60 8 of 8 against 0 of 8" in text
    )


def test_the_search_for_a_c2_counts_every_best_evolved_at_15_alone():
    """A C2: evolved at 15 (the fixed experiment or an ablation of it), near-optimal at 15 and
    holding down to 5. A varying-height best that would qualify is not one; finding none says,
    set by set, what the runs tried bound; the nearest are those that hold lowest, the highest
    E at 15 first among equals, those that hold nowhere last."""
    from sagabot.evolution.ablations import Ablation

    def low_at(name, mean, height):  # fine from height up, lost below it
        run = scored_run(name, mean, 30)
        for point in run["generalisation"]:
            if point["wall_height"] < height:
                point["mean"] = point["worst"] = 5.0
        return run

    narrow = Ablation("fixed", {"genotype.max_accept_degrees": 60.0}, "experiment")
    wide = Ablation("varying", {"genotype.max_accept_degrees": 60.0}, "experiment")
    settings = {"narrow": narrow.settings(), "wide": wide.settings()}
    nowhere = scored_run("p0", 70.0, 30)
    nowhere["generalisation"][-1] = {"wall_height": 20.0, "worst": 0.0, "mean": 0.0}
    scored = {
        "fixed": [nowhere] + [low_at(f"p{k}", 66.0 + k, 15.0) for k in range(1, 8)],
        "varying": [scored_run(f"p{k}", 70.0, 30) for k in range(8)],
        "ablations/narrow": [low_at(f"p{k}", 70.0 - k, 10.0) for k in range(7)]
        + [scored_run("p7", 40.0, 30)],  # holds from 5, but not near-optimal (64 is)
        "ablations/wide": [scored_run(f"p{k}", 70.0, 30) for k in range(8)],
    }
    search = summarise(scored, 80.0, settings)["c2_search"]
    assert list(search["sets"]) == ["fixed", "ablations/narrow"]
    assert search["sets"]["ablations/narrow"] == {
        "tried": 8,
        "generations": 100,
        "near_optimal": 7,
        "found": 0,
        "found_ci95": pytest.approx(share_interval(0, 8)),
    }
    assert (search["tried"], search["near_optimal"], search["found"]) == (16, 15, [])
    # The narrow ones hold down to 10 (the highest E first), then the fixed ones to 15 (p0,
    # which fails at 20, holds nowhere and comes last).
    assert [r["run"] for r in search["nearest"]] == [f"ablations/narrow/p{k}" for k in range(5)]
    assert {r["holds_down_to"] for r in search["nearest"]} == {10.0}
    everyone = summarise(scored, 80.0, settings)
    text = markdown(everyone, scored, 32, settings)
    assert "Tried: 16 bests, 15 of them near-optimal. None found." in text
    assert "ablations/narrow (100 generations) 0 of 8, 7 near-optimal, 32% or less" in text

    scored["ablations/narrow"][7] = scored_run("p7", 70.0, 30)
    search = summarise(scored, 80.0, settings)["c2_search"]
    assert search["found"] == ["ablations/narrow/p7"]
    assert search["nearest"][0] == {
        "run": "ablations/narrow/p7",
        "mean": 70.0,
        "holds_down_to": 5.0,
    }
    assert search["sets"]["ablations/narrow"]["found_ci95"] == pytest.approx(share_interval(1, 8))
    text = markdown(summarise(scored, 80.0, settings), scored, 32, settings)
    assert "Found 1: ablations/narrow/p7." in text
    assert "ablations/narrow (100 generations) 1 of 8, 8 near-optimal, 2% to 47%" in text
    # Without the ablations' settings only the fixed experiment is searched.
    assert list(summarise(scored, 80.0)["c2_search"]["sets"]) == ["fixed"]
    # Those that hold nowhere come after those that hold somewhere.
    fixed_only = summarise({"fixed": scored["fixed"], "varying": []}, 80.0)["c2_search"]
    holds = [r["holds_down_to"] for r in fixed_only["nearest"]]
    assert holds == [15.0] * 5 and [r["mean"] for r in fixed_only["nearest"]] == [
        73,
        72,
        71,
        70,
        69,
    ]
    every = summarise({"fixed": scored["fixed"][:2], "varying": []}, 80.0)["c2_search"]
    assert [r["holds_down_to"] for r in every["nearest"]] == [15.0, None]


def test_the_same_bests_under_8_x_8_are_counted_and_tested_pairwise():
    """Where the bests were also scored under 8 x 8 samples, each set says how many hold from 5
    and from 7.5 under it, and McNemar's exact test of the change from 4 x 4."""

    def sampled(name, fine_at_5):
        run = scored_run(name, 70.0, 30)
        run["generalisation"][0] = {"wall_height": 5.0, "worst": 0.0, "mean": 5.0}
        fine = [dict(p) for p in run["generalisation"]]
        fine[0]["mean"] = fine_at_5
        run["sampling"] = {
            "fine_curve": fine,
            "heights": [5.0, 15.0],
            "wall_extent_deg": [[9.5, 6.3], [9.5, 33.7]],
            "mount_deg": 40.0,
            "accept_deg": 24.0,
            "nearest_row_deg": 3.0,
            "centre": [0.25, 0.25],
            "fine_centre": [0.25, 0.25],
            "fine_holds_down_to": 5.0 if fine_at_5 == 70.0 else 10.0,
        }
        return run

    scored = {
        "fixed": [sampled(f"p{k}", 70.0) for k in range(6)] + [sampled("p6", 5.0)],
        "varying": [sampled(f"p{k}", 5.0) for k in range(7)],
    }
    summary = summarise(scored, oracle=80.0)
    fine = summary["fixed"]["fine"]
    assert summary["fixed"]["holds_from_5"] == 0
    assert fine["holds_from_5"] == 6 and fine["holds_down_to"] == [5.0] * 6 + [10.0]
    assert fine["holds_from_5_change"] == {"gained": 6, "lost": 0}
    assert fine["holds_from_5_p"] == pytest.approx(2 / 64)
    assert summary["varying"]["fine"]["holds_from_5_p"] == 1.0
    lines = [
        line for line in markdown(summary, scored, 32, {}).splitlines() if line.startswith("- ")
    ]
    assert (
        "- fixed: 6 of 7 hold from 5 (4 x 4: 0; 6 gained, 0 lost, McNemar's exact p = 0.031); "
        "6 of 7 hold from 7.5 (4 x 4: 0; 6 gained, 0 lost, McNemar's exact p = 0.031): "
        "a change the test supports."
    ) in lines
    assert any(
        line.startswith("- varying: 0 of 7") and "no change the test can tell" in line
        for line in lines
    )
