"""The issue-17 benchmarks (hybrid tuning, personas, granularity, k-way questions): tiny real
runs."""

import json

import pytest

from benchmarks import hybrid_tuning, personas


def test_walk_iterations_reads_the_best_guess_outcomes():
    def run(outcomes):
        return {"iterations": [{"best_outcome": o} for o in outcomes]}

    assert hybrid_tuning.walk_iterations(run(["fall", "walk", "chatter", "walk", "walk"]), 5) == (
        2,
        4,
    )
    assert hybrid_tuning.walk_iterations(run(["walk"] * 3), 3) == (1, 1)
    assert hybrid_tuning.walk_iterations(run(["fall", "walk", "fall"]), 3) == (2, 4)  # never kept
    assert hybrid_tuning.walk_iterations(run(["fall"] * 3), 3) == (4, 4)


def test_a_best_guess_walks_when_most_of_its_judging_episodes_walk():
    assert hybrid_tuning.majority_walks(["walk", "chatter", "walk"])  # 2 of 3: a majority
    assert not hybrid_tuning.majority_walks(["walk", "fall"])  # 1 of 2 is not
    assert not hybrid_tuning.majority_walks([])


def test_walk_counts_ask_only_for_the_best_guesses_that_decide_them():
    a, b, c, d = (1.0,), (2.0,), (3.0,), (4.0,)
    best = [None, a, b, a, c, d, d]  # 7 iterations
    known = {}
    asked = []

    def verdict(g):
        return known.get(g)

    while True:
        counts, pending = hybrid_tuning.walk_counts(best, verdict, 7)
        if counts is not None:
            break
        asked.append(sorted(pending))
        known.update({g: {a: False, b: True, c: False, d: True}[g] for g in pending})
    assert counts == (3, 6)  # b at iteration 3 walks first; d walks from iteration 6 on
    assert asked == [[a, d], [b, c]]  # both ends first, then one step in from each
    # the same counts as judging every best guess, and the ones in between never asked for
    walks = [g is not None and known.get(g, g == b) for g in best]
    assert hybrid_tuning.walk_iterations({"iterations": []}, 7, walks) == counts
    assert hybrid_tuning.walk_counts([None, None], verdict, 2) == ((3, 3), set())


def test_a_longer_lookahead_gives_the_same_counts_in_fewer_rounds():
    rng = __import__("numpy").random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 30))
        best = [None if rng.random() < 0.1 else (float(rng.integers(8)),) for _ in range(n)]
        walks = {(float(k),): bool(rng.random() < 0.6) for k in range(8)}
        truth = hybrid_tuning.walk_iterations(
            {"iterations": []}, n, [g is not None and walks[g] for g in best]
        )
        rounds = {}
        for lookahead in (1, 4):
            known, count = {}, 0
            while True:
                counts, pending = hybrid_tuning.walk_counts(best, known.get, n, lookahead)
                if counts is not None:
                    break
                assert len(pending) <= 2 * lookahead
                known.update({g: walks[g] for g in pending})
                count += 1
            assert counts == truth
            rounds[lookahead] = count
        assert rounds[4] <= rounds[1]


def test_a_tiny_hybrid_check_run_reports_every_tuner_and_problem(tmp_path):
    report = hybrid_tuning.main(
        ["--part", "checks", "--check-seeds", "2", "--iterations", "6", "--out", str(tmp_path)]
    )
    saved = json.loads((tmp_path / "hybrid_tuning.json").read_text())
    assert saved["check_seeds"] == [0, 1]
    assert set(report["checks"]) == set(hybrid_tuning.CHECKS)
    for entry in report["checks"].values():
        assert set(entry["tuners"]) == set(hybrid_tuning.TUNERS)
        assert set(entry["paired_final"]) == {"ordinal", "preference", "metric-bo"}


def test_a_tiny_persona_run_ranks_every_tuner_per_persona(tmp_path):
    report = personas.main(
        ["--seeds", "2", "--iterations", "2", "--duration", "0.3", "--tuners", "ordinal",
         "random", "--workers", "1", "--out", str(tmp_path)]
    )  # fmt: skip
    assert set(report["personas"]) == {"expert", "naive"}
    for summary in report["personas"].values():
        assert sorted(e["rank"] for e in summary["tuners"].values()) == [1, 2]
    assert json.loads((tmp_path / "personas.json").read_text())["seeds"] == [0, 1]


def test_a_tiny_granularity_run_compares_the_three_grids(tmp_path):
    from benchmarks import granularity

    report = granularity.main(["--seeds", "2", "--iterations", "5", "--out", str(tmp_path)])
    assert set(report["problems"]) == set(granularity.PROBLEMS)
    for summary in report["problems"].values():
        assert set(summary["tuners"]) == {"adaptive", "coarse", "fine"}
        assert set(summary["paired_final"]) == {"coarse", "fine"}
    assert (tmp_path / "granularity.png").stat().st_size > 0


def test_answers_are_counted_per_rule():
    from benchmarks import kway_questions as kw

    assert kw.answers_after("previous", 10) == 9 and kw.answers_after("3-round", 10) == 3
    curve = [[0.9, 0.8, 0.7, 0.6, 0.5, 0.4]]
    assert kw.regret_after_answers("3-way", curve, 2).tolist() == [0.7]  # after episode 3
    assert kw.regret_after_answers("3-round", curve, 2).tolist() == [0.4]  # after episode 6


def test_a_tiny_kway_run_reports_every_rule_per_iteration_and_per_answer(tmp_path):
    from benchmarks import kway_questions as kw

    report = kw.main(["--space", "6", "--seeds", "2", "--iterations", "6", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "kway_questions.json").read_text())
    assert saved["seeds"] == [0, 1]
    summary = report["spaces"]["6"]
    assert set(summary["tuners"]) == {*kw.PER_EPISODE, *kw.ROUNDS}
    assert summary["answers"] == 3  # 9 episodes of 3-round: 3 answers
    assert set(summary["paired"]) == {*kw.PER_EPISODE, *kw.ROUNDS} - {"previous"}
    assert (tmp_path / "kway_questions_6.png").stat().st_size > 0


def test_a_tiny_hybrid_amber_run_judges_every_best_guess(tmp_path):
    report = hybrid_tuning.main(
        ["--part", "amber", "--amber-seeds", "2", "--iterations", "2", "--duration", "0.3",
         "--tuners", "hybrid", "metric-bo", "--judge-episodes", "3", "--workers", "1",
         "--out", str(tmp_path)]
    )  # fmt: skip
    amber = report["amber"]
    assert amber["judge_episodes"] == 3 and set(amber["tuners"]) == {"hybrid", "metric-bo"}
    ((tag, judged),) = json.loads((tmp_path / "judged.json").read_text()).items()
    assert tag.startswith("amber-lab-0.3s-")
    assert judged and all(len(rows) == 3 for rows in judged.values())
    for entry in amber["tuners"].values():
        assert all(1 <= f <= 3 for f in entry["first_walk"])  # 3 = never, in 2 iterations
        assert len(entry["final_best_walk_episodes"]) == 2  # every final best guess judged
        assert all(0 <= k <= 3 for k in entry["final_best_walk_episodes"])
    assert set(amber["paired_first_walk"]) == {"metric-bo"}


def test_a_tiny_hybrid_cassie_run_classes_cassie_outcomes(tmp_path):
    from gains_gym.envs.cassie import OUTCOMES

    report = hybrid_tuning.main(
        ["--part", "cassie", "--cassie-seeds", "2", "--cassie-iterations", "2", "--duration",
         "0.3", "--tuners", "hybrid", "preference", "--judge-episodes", "1", "--workers", "1",
         "--out", str(tmp_path)]
    )  # fmt: skip
    cassie = report["cassie"]
    assert cassie["iterations"] == 2 and set(cassie["tuners"]) == {"hybrid", "preference"}
    ((tag, judged),) = json.loads((tmp_path / "judged.json").read_text()).items()
    assert tag.startswith("cassie-lab-0.3s-")
    assert all(len(rows) == 1 and rows[0][1] in OUTCOMES for rows in judged.values())
    text = hybrid_tuning.format_report(report)
    assert "cassie (2 seeds, lab, 0.3 s, 2 iterations)" in text
    assert text.splitlines()[0] == "hybrid tuning, 90%-correct operator"  # no checks' count


def test_a_thompson_variant_runs_as_its_own_tuner_and_is_the_base_of_the_pairs(tmp_path):
    from gains_gym.sweep import Variant

    (variant,) = Variant.from_table(hybrid_tuning.VARIANTS, ["hybrid-thompson"])
    assert (variant.name, variant.label) == ("hybrid", "hybrid-thompson")
    assert variant.options == {"acquisition": "thompson"}
    report = hybrid_tuning.main(
        ["--part", "amber", "--amber-seeds", "2", "--iterations", "2", "--duration", "0.3",
         "--tuners", "hybrid-thompson", "preference-thompson", "--base", "hybrid-thompson",
         "--judge-episodes", "0", "--workers", "1", "--out", str(tmp_path)]
    )  # fmt: skip
    assert report["tuners"] == ["hybrid-thompson", "preference-thompson"]
    assert set(report["amber"]["paired_first_walk"]) == {"preference-thompson"}
    text = hybrid_tuning.format_report(report)
    assert "hybrid-thompson - preference-thompson" in text
    with pytest.raises(SystemExit):  # the base must be among the tuners run
        hybrid_tuning.main(["--part", "amber", "--tuners", "hybrid", "preference",
                            "--base", "hybrid-thompson", "--out", str(tmp_path)])  # fmt: skip
