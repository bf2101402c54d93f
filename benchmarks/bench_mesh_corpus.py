"""Meshes nobody here wrote, each alone on the table: loaded and settled, refused with one line,
or crashed (issue 30, part 2).

    python benchmarks/bench_mesh_corpus.py --limit 200 --out benchmarks/results/mesh-corpus.json

The corpus is pybullet's `pybullet_data` (zlib licence): its 1000 procedurally generated
`random_urdfs` objects at their URDFs' own scales, and its `objects`/`toys` meshes. The wheel is
fetched with `pip download` into --cache (about 100 MB, once; pybullet is not installed) and
its meshes read from there: nothing of it enters the repository. Each mesh is dropped alone,
at a seeded pose, into the station and settled (`prepare_scene`); the row records what
happened, the decomposition's method and pieces, and the time to decompose (cold cache) and to
settle. A crash is any exception other than the one-line refusals (`InputError`, `SceneError`,
`SimulatorFault`: a simulator fault the episode records is counted apart, as "fault").
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

from ge_drake.core.blocks import SHAPES
from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json
from ge_drake.core.meshes import mesh_shape_name
from ge_drake.core.scene import ObjectSpec, SceneError, SceneSpec
from ge_drake.core.validation import InputError, one_line
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.outcomes import SimulatorFault
from ge_drake.sim.station import StationCache

WHEEL = "pybullet==3.2.7"


def fetch_corpus(cache: Path) -> Path:
    """pybullet_data, extracted under `cache` (downloaded the first time)."""
    data = cache / "pybullet_data"
    if data.is_dir():
        return data
    cache.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-m", "pip", "download", WHEEL, "--no-deps", "-d", str(cache), "-q"], check=True)
    wheel = next(cache.glob("pybullet-*.whl"))
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(cache, [n for n in archive.namelist() if n.startswith("pybullet_data/")])
    return data


def corpus_meshes(data: Path) -> list[tuple[Path, float]]:
    """(mesh, scale): every random_urdfs object at its URDF's scale, then objects and toys (1:1)."""
    found = []
    for urdf in sorted((data / "random_urdfs").glob("*/*.urdf")):
        scale = re.search(r'scale="([0-9.eE+-]+)', urdf.read_text())
        found.append((urdf.with_suffix(".obj"), float(scale.group(1)) if scale else 1.0))
    for folder in ("objects", "toys"):
        found += [(p, 1.0) for p in sorted((data / folder).glob("*.obj")) if not p.stem.endswith("_col")]
    return found


def try_mesh(cache: StationCache, mesh: Path, scale: float, k: int) -> dict:
    rng = np.random.default_rng(k)
    row = {"mesh": corpus_name(mesh), "scale": scale}
    started = time.perf_counter()
    try:
        shape = mesh_shape_name(mesh, scale)
        made = SHAPES[shape]  # decomposes (or reads the cache)
        row["decompose_s"] = time.perf_counter() - started
        row["pieces"] = len(made.pieces) if hasattr(made, "pieces") else None
        rpy = tuple(float(a) for a in rng.uniform(-np.pi, np.pi, 3))
        spec = SceneSpec("case", mesh.stem, (ObjectSpec(shape, "red", (200, 30, 30), (-0.5, 0.0, 0.12), rpy),), 0)
        settle_started = time.perf_counter()
        prepare_scene(cache.for_scene(spec), spec)
        row.update(outcome="loaded", settle_s=time.perf_counter() - settle_started)
    except (InputError, SceneError) as error:
        row.update(outcome="refused", reason=one_line(error))
    except SimulatorFault as error:
        row.update(outcome="fault", reason=one_line(error))
    except Exception as error:  # what the issue counts as a crash
        row.update(outcome="crashed", reason=f"{type(error).__name__}: {one_line(error)[:300]}")
    row["wall_s"] = time.perf_counter() - started
    return row


def corpus_name(mesh: Path) -> str:
    """The mesh's name in the corpus (random_urdfs/000/000.obj): a row's key."""
    return str(mesh.relative_to(mesh.parents[2]))


def finished_rows(out: Path) -> list[dict]:
    """The rows of an earlier run of this corpus into `out`, to resume from ([] if none)."""
    if not out.is_file():
        return []
    earlier = json.loads(out.read_text())
    return earlier["rows"] if earlier.get("corpus") == WHEEL else []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "ge_drake" / "corpus")
    parser.add_argument("--limit", type=int, default=200, help="meshes to try, in the corpus's order")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    meshes = corpus_meshes(fetch_corpus(args.cache))
    chosen = meshes[: args.limit - 7] + meshes[-7:] if args.limit < len(meshes) else meshes  # objects, toys too
    rows = finished_rows(args.out)  # a run stopped early resumes: its rows are kept, not redone
    done = {r["mesh"] for r in rows}
    for k, (mesh, scale) in enumerate(chosen):
        if corpus_name(mesh) in done:
            continue
        # A station per mesh: a StationCache grows its pool to hold every shape it has seen, and
        # over 115 meshes one process reached 24 GB and was killed for memory (2026-12-21).
        rows.append(try_mesh(StationCache(Config()), mesh, scale, k))
        print(json.dumps(rows[-1]), flush=True)
        counts = {o: sum(r["outcome"] == o for r in rows) for o in ("loaded", "refused", "fault", "crashed")}
        atomic_write_json(args.out, {"corpus": WHEEL, "meshes": len(rows), "counts": counts, "rows": rows})
    print(json.dumps(counts))


if __name__ == "__main__":
    main()
