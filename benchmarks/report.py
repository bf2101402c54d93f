"""Prints the markdown tables of BENCHMARKS.md from the result files in benchmarks/results/.

python benchmarks/report.py
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def load(name: str) -> dict | None:
    path = RESULTS / name
    return json.loads(path.read_text()) if path.exists() else None


def ms(s: dict, scale: float = 1.0) -> str:
    if not s or not s.get("n"):
        return "-"
    return f"{scale * s['mean']:.2f} ± {scale * s['std']:.2f} (p95 {scale * s['p95']:.2f}, n={s['n']})"


def pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


def interval(ci) -> str:
    return f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def summaries_per_object_count(prefix: str):
    """(objects, summary) of the finished `prefix-N.json` runs, N = 10 and 20."""
    for n in (10, 20):
        d = load(f"{prefix}-{n}.json")
        if d and "summary" in d:
            yield n, d["summary"]


def station() -> None:
    print(
        "| objects | drop + settle wall (s) | settle sim (s) | render + heightmap (ms) | settled | RSS first -> last (MB) | rebuilds |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for n, s in summaries_per_object_count("station"):
        print(
            f"| {n} | {ms(s.get('drop_and_settle_wall_s'))} | {ms(s['settle_sim_s'])} | "
            f"{ms(s['render_heightmap_ms'])} | {pct(s['settled_fraction'])} | "
            f"{s['rss_mb_first']:.0f} -> {s['rss_mb_last']:.0f} | {s['station_rebuilds']} |"
        )


EXECUTION_RUNS = ("execution-10.json", "execution-20.json", "execution-20-repeat.json", "execution-20-repeat2.json")


def execution() -> None:
    print(
        "| objects | step (ms) | wall s / action | wall s / grasp | wall s / push | of which settling after | blocks awake (mean) | late wakes / action | real-time factor | grasps lifting a block |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in EXECUTION_RUNS:
        d = load(name)
        if not d or "summary" not in d:
            continue
        s = d["summary"]
        objects = f"{s['objects']} (repeat)" if "repeat" in name else s["objects"]
        print(
            f"| {objects} | {1000 * s.get('time_step_s', 0.004):g} | {ms(s['wall_s_per_action'])} | "
            f"{ms(s['wall_s_per_grasp'])} | {ms(s['wall_s_per_push'])} | "
            f"{ms(s.get('settle_wall_s'))} | {ms(s.get('awake_blocks'))} | {ms(s.get('late_wakes_per_action'))} | "
            f"{s['real_time_factor']:.2f} | {s['grasp_success']}/{s['grasps']} |"
        )


GRASP_PAIRS = {
    "fast_vs_full_1ms": "fast vs full fidelity (1 ms): **the issue's figure**",
    "fast_vs_fast_shifted": "fast vs fast started half a step (2 ms) later: the fast setting's own chaos",
    "fast_2ms_vs_full_1ms": "the fast settings at a 2 ms step vs full fidelity (1 ms)",
    "fast_3ms_vs_full_1ms": "the fast settings at a 3 ms step vs full fidelity (1 ms)",
    "full_1ms_vs_full_1ms_shifted": "full fidelity vs full fidelity started half a step (0.5 ms) later: "
    "the floor of any comparison with it",
}
PUSH_DIFFS = {
    "push_target_diff_fast_vs_1ms_m": "fast vs full 1 ms",
    "push_target_diff_0.5ms_vs_1ms_m": "full 0.5 ms vs full 1 ms (the noise floor)",
    "push_target_diff_fast_vs_shifted_m": "fast vs fast started 2 ms later",
    "push_target_diff_fast_2ms_vs_1ms_m": "fast at 2 ms vs full 1 ms",
    "push_target_diff_fast_3ms_vs_1ms_m": "fast at 3 ms vs full 1 ms",
}


def fidelity() -> None:
    d = load("fidelity.json")
    if not d or "summary" not in d:
        return
    s = d["summary"]
    print(f"Grasps ({s['grasps']}), the same block lifted (or none):\n")
    print("| settings compared | agree | rate (95% Wilson) |")
    print("| --- | --- | --- |")
    for key, label in GRASP_PAIRS.items():
        e = s["grasp_agreement_pairs"].get(key)
        if e and e["n"]:
            print(f"| {label} | {e['agree']}/{e['n']} | {pct(e['rate'])} {interval(e['wilson95'])} |")
    print(f"\nPushes ({s['pushes']}), distance between the target's final positions (cm):\n")
    print("| settings compared | distance (cm): mean ± std (p95, n) | median (cm) |")
    print("| --- | --- | --- |")
    for key, label in PUSH_DIFFS.items():
        if s.get(key, {}).get("n"):
            print(f"| {label} | {ms(s[key], 100)} | {100 * s[key]['p50']:.2f} |")
    wall = s["wall_s"]
    print(
        "\n- wall s per action: "
        + "; ".join(f"{name} {ms(v)}" for name, v in wall.items() if v.get("n"))
        + f"; full 1 ms / fast {wall['full_1ms']['mean'] / wall['fast']['mean']:.1f}x"
    )
    print(f"- late wakes per fast action (a moving block found touching a sleeping one): {ms(s['late_wakes_fast'])}")


def crosscheck() -> None:
    d = load("crosscheck.json")
    if not d or "summary" not in d:
        return
    print(
        "| kind | objects | scenes | candidates | SCT accepts | exact accepts | unsafe (vs true) | missed (vs true) | unsafe (vs heightmap) | missed (vs heightmap) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for kind, groups in d["summary"].items():
        for name, e in groups.items():
            hm = e["vs_heightmap"]
            print(
                f"| {kind} | {name} | {e['scenes']} | {e['n_candidates']} | {e['sct_accept']} | {e['exact_accept']} | "
                f"{pct(e['unsafe_rate'])} {interval(e['unsafe_rate_wilson95'])} | "
                f"{pct(e['missed_rate'])} {interval(e['missed_rate_wilson95'])} | "
                f"{pct(hm['unsafe_rate'])} {interval(hm['unsafe_rate_wilson95'])} | "
                f"{pct(hm['missed_rate'])} {interval(hm['missed_rate_wilson95'])} |"
            )
    print()
    for kind, groups in d["summary"].items():
        e = groups["all"]
        print(
            f"- {kind}: SCT {e['sct_candidates_per_s']:.3g} candidates/s, exact (true geometry) "
            f"{e['exact_candidates_per_s']:.3g} candidates/s, ratio {e['sct_candidates_per_s'] / e['exact_candidates_per_s']:.0f}x"
        )


def model_checked() -> None:
    for name, label in (
        ("model-checked.json", "3 mm clearance"),
        ("model-checked-zero-clearance.json", "zero clearance"),
    ):
        d = load(name)
        if d and "summary" in d:
            print(f"{label} (`benchmarks/results/{name}`):\n")
            model_checked_rows(d)
            print()


def model_checked_rows(d: dict) -> None:
    for mode in ("off", "on"):
        s = d["summary"][mode]
        print(
            f"- mode {mode}: {s['struck']}/{s['sct_grasps']} SCT grasps struck a block on descent = "
            f"{pct(s['strike_rate'])} {interval(s['strike_rate_wilson95'])}; target lifted {s['target_lifted']}; "
            f"candidates removed by the exact check {s['removed_by_exact']}; fallbacks {s['fallback_grasps']} "
            f"({s['fallback_struck']} struck)"
            + (
                f"; fallback pushes {s['fallback_pushes']}; no action {s['no_action']}; executed grasps the "
                f"zero-clearance exact check rejects {s['executed_grasps_exact_rejects']}/{s['executed_grasps']}"
                if "executed_grasps" in s
                else ""
            )
        )


if __name__ == "__main__":
    for title, fn in (
        ("station", station),
        ("execution", execution),
        ("fidelity", fidelity),
        ("crosscheck", crosscheck),
        ("model-checked", model_checked),
    ):
        print(f"### {title}\n")
        fn()
        print()
