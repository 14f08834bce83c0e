"""bench/bench_rooms.py's docs table: each part's figures, a policy check that measured only the
optimal share (check_room_agent's optimal_only) shown as not measured, not as 0 %."""

from __future__ import annotations

from bench.bench_rooms import docs_table, public_command


def test_the_table_shows_a_second_veil500_run_and_an_unmeasured_share():
    entry = {"goals": 2, "solved": 1, "optimal": 1, "solved_share": 0.5, "optimal_share": 0.5,
             "start_states": 6, "policy_reaches_goal": None, "policy_optimal": 0.5}  # fmt: skip
    data = {
        "command": "python -m bench.bench_rooms --part veil500 --starts 3 --store-as veil500-starts",
        "date": "2026-12-24",
        "training": {"goals": 202, "labelled_states": 95264, "steps": 2000, "stopped": "steps", "cpu_s": 282},
        "test_goals_by_objective": {"Boiling Water": 8},
        "objectives": {"Boiling Water": entry},
    }
    table = docs_table({"veil500-starts": data})
    assert "policy check on sampled start states" in table
    assert "| Boiling Water | 2 of 8 | 1 (50 %) | 1 | 6 | – | 50 % |" in table


def test_the_command_shown_leaves_the_work_folder_out():
    assert public_command("python -m bench.bench_rooms --work /somewhere --part veil500") == (
        "python -m bench.bench_rooms --part veil500"
    )


def test_a_run_stored_under_its_own_name_gets_a_table_with_its_title_and_its_training_pairs():
    entry = {"goals": 4, "solved": 3, "optimal": 2, "solved_share": 0.75, "optimal_share": 0.5,
             "start_states": 0, "policy_reaches_goal": None, "policy_optimal": None}  # fmt: skip
    data = {
        "command": "python -m bench.bench_rooms --part veil500 --store-as veil500-round2",
        "date": "2026-12-24",
        "title": "VEIL-500 9-10, round 2",
        "training": {"goals": 202, "labelled_states": 9, "steps": 20, "stopped": "steps", "cpu_s": 3},
        "objectives": {"Party": entry},
        "training_goals_checked": 6,
        "training_objectives": {"Party": entry | {"goals": 6, "solved": 5, "optimal": 4}},
    }
    table = docs_table({"veil500-round2": data})
    assert (
        "On its own 6 training pairs, greedy from the initial state: 5 solved, 4 optimally (Party 5/6)."
        in table
    )
    assert "**VEIL-500 9-10, round 2** (`python -m bench.bench_rooms" in table
    assert "| Party | 4 | 3 (75 %) | 2 | 0 | – | – |" in table
