"""Do two benchmark runs agree trial by trial? For each job of POLICY in both OUT_A and OUT_B
(POLICY_B in OUT_B where a policy was renamed),
compares what decides the tables: success, motions, failure and each action's primitive,
outcome and lifted object. Prints the count and the first differences; exits 1 on any.

Drake is bit-identical for the same seed on the same machine, so a policy whose code did not
change reproduces its earlier trials exactly: this is how an earlier row is shown still valid.

    python benchmarks/same_trials.py benchmarks/results/table1 /tmp/check baseline
    python benchmarks/same_trials.py benchmarks/results/table1 /tmp/check ge ge_geometry_only
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def rows(folder: Path, policy: str) -> dict[int, dict]:
    path = folder / policy / "trials.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {r["job"]: r for r in records if r["ok"]}


def decisive(record: dict) -> dict:
    result = record["result"]
    return {
        "success": result["success"],
        "motions": result["motions"],
        "failure": result["failure"],
        "actions": [(a["primitive"], a["outcome"], a["lifted_object"]) for a in result["actions"]],
    }


def main() -> int:
    if len(sys.argv) not in (4, 5):
        print("usage: python benchmarks/same_trials.py OUT_A OUT_B POLICY [POLICY_B]", file=sys.stderr)
        return 2
    a, b, policy = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    policy_b = sys.argv[4] if len(sys.argv) == 5 else policy
    old, new = rows(a, policy), rows(b, policy_b)
    common = sorted(set(old) & set(new))
    different = [job for job in common if decisive(old[job]) != decisive(new[job])]
    print(f"{policy} / {policy_b}: {len(common)} trials in both, {len(common) - len(different)} identical")
    for job in different[:5]:
        print(f"  job {job}: {decisive(old[job])}\n      vs {decisive(new[job])}")
    return 1 if different or not common else 0


if __name__ == "__main__":
    raise SystemExit(main())
