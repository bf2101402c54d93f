"""Meshes nobody here wrote, each alone on the table: loaded and settled, refused with one line,
or crashed (issue 30, part 2).

    python benchmarks/bench_mesh_corpus.py --limit 200 --out benchmarks/results/mesh-corpus.json
    python benchmarks/bench_mesh_corpus.py --out benchmarks/results/mesh-corpus.json \
        --write-mesh-dir ~/.cache/ge_drake/corpus-meshes  # the loaded ones, for --protocol novel

The corpus is pybullet's `pybullet_data` (zlib licence): its 1000 procedurally generated
`random_urdfs` objects at their URDFs' own scales, and its `objects`/`toys` meshes. The wheel is
fetched with `pip download` into --cache (about 100 MB, once; pybullet is not installed) and
its meshes read from there: nothing of it enters the repository. Each mesh is dropped alone,
at a seeded pose, into the station and settled (`prepare_scene`); the row records what
happened, the decomposition's method and pieces, and the time to decompose (cold cache) and to
settle. A crash is any exception other than the one-line refusals (`InputError`, `SceneError`,
`SimulatorFault`: a simulator fault the episode records is counted apart, as "fault").

Then the generated hard cases (`hard_meshes.py`: thin plates, a sheet, an open cup, duplicated
and nearly coincident vertices, a sliver, inverted normals, 5 mm, 0.3 m, 200k faces), alone the
same way; then every mesh that loaded alone, once more as one of 10 objects of a seeded random
scene (the rest blocks, dropped in the random protocol's waves): `clutter_outcome`.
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
import yaml
from hard_meshes import write_hard_cases
from tqdm import tqdm

from ge_drake.core.blocks import SHAPES
from ge_drake.core.config import Config
from ge_drake.core.files import atomic_write_json, atomic_write_text
from ge_drake.core.meshes import mesh_shape_name
from ge_drake.core.scene import ObjectSpec, SceneError, SceneSpec, random_scene
from ge_drake.core.validation import InputError, one_line
from ge_drake.sim.episode import prepare_scene
from ge_drake.sim.outcomes import SimulatorFault
from ge_drake.sim.station import StationCache

WHEEL = "pybullet==3.2.7"
OUTCOMES = ("loaded", "refused", "fault", "crashed", "skipped")  # skipped: clutter, for a mesh refused alone
CLUTTER_OBJECTS = 10
CLUTTER_SEED_BASE = 630000
TEST_MESHES = {p.name for p in (Path(__file__).resolve().parents[1] / "tests" / "data" / "meshes").glob("*.obj")}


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


def try_mesh(mesh: Path, scale: float, k: int, name: str) -> dict:
    """The mesh alone, dropped at a seeded pose: the row's outcome (and why), pieces and times."""
    rng = np.random.default_rng(k)
    row = {"mesh": name, "scale": scale}
    started = time.perf_counter()

    def alone() -> SceneSpec:
        shape = mesh_shape_name(mesh, scale)
        made = SHAPES[shape]  # decomposes (or reads the cache)
        row["decompose_s"] = time.perf_counter() - started
        row["pieces"] = len(made.pieces) if hasattr(made, "pieces") else None
        rpy = tuple(float(a) for a in rng.uniform(-np.pi, np.pi, 3))
        return SceneSpec("case", mesh.stem, (ObjectSpec(shape, "red", (200, 30, 30), (-0.5, 0.0, 0.12), rpy),), 0)

    row.update(settled(alone))
    row["wall_s"] = time.perf_counter() - started
    return row


def try_in_clutter(mesh: Path, scale: float, k: int) -> dict:
    """The mesh as one of a seeded random scene of `CLUTTER_OBJECTS`, the rest blocks, dropped
    in the random protocol's waves: clutter_outcome (and why) and the settle's time."""
    config = Config()

    def clutter() -> SceneSpec:
        shape = mesh_shape_name(mesh, scale)
        return random_scene(
            CLUTTER_OBJECTS,
            CLUTTER_SEED_BASE + k,
            meshes=(shape,),
            mesh_fraction=1 / CLUTTER_OBJECTS,
            workspace=config.workspace,
            scene=config.scene,
        )

    return {f"clutter_{key}": value for key, value in settled(clutter).items()}


def settled(scene) -> dict:
    """Builds `scene()` (a SceneSpec) in a fresh station and settles it: outcome loaded, refused
    (one line), fault (a recorded SimulatorFault) or crashed (anything else), and settle_s.

    A station per mesh: a StationCache grows its pool to hold every shape it has seen, and over
    115 meshes one process reached 24 GB and was killed for memory (2026-12-21)."""
    try:
        spec = scene()
        started = time.perf_counter()
        prepare_scene(StationCache(Config()).for_scene(spec), spec)
        return {"outcome": "loaded", "settle_s": time.perf_counter() - started}
    except (InputError, SceneError) as error:
        return {"outcome": "refused", "reason": one_line(error)}
    except SimulatorFault as error:
        return {"outcome": "fault", "reason": one_line(error)}
    except Exception as error:  # what the issue counts as a crash
        return {"outcome": "crashed", "reason": f"{type(error).__name__}: {one_line(error)[:300]}"}


def corpus_name(mesh: Path) -> str:
    """The mesh's name in the corpus (random_urdfs/000/000.obj): a row's key."""
    return str(mesh.relative_to(mesh.parents[2]))


def finished_rows(out: Path) -> list[dict]:
    """The rows of an earlier run of this corpus into `out`, to resume from ([] if none)."""
    if not out.is_file():
        return []
    earlier = json.loads(out.read_text())
    return earlier["rows"] if earlier.get("corpus") == WHEEL else []


def write_mesh_dir(folder: Path, data: Path, rows: list[dict]) -> int:
    """A folder `--mesh-dir` reads: a link to each mesh the corpus run loaded, and meshes.yaml
    with its scale. The meshes it refused are left out (a mesh folder refuses them), and so are
    the test meshes (tests/data/meshes): the novel protocol on the corpus draws objects the
    suite and the earlier novel runs never used."""
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.obj"):
        stale.unlink()
    scales, files = {}, {corpus_name(mesh): mesh for mesh, _ in corpus_meshes(data)}
    for row in rows:
        if row["outcome"] != "loaded" or row.get("set") == "hard" or Path(row["mesh"]).name in TEST_MESHES:
            continue
        name = row["mesh"].replace("/", "-")
        link = folder / (name if name.endswith(".obj") else f"{name}.obj")
        link.unlink(missing_ok=True)
        link.symlink_to(files[row["mesh"]])
        scales[link.name] = row["scale"]
    atomic_write_text(folder / "meshes.yaml", yaml.safe_dump(scales))
    return len(scales)


def counts(rows: list[dict], key: str) -> dict:
    """Outcomes under `key` (outcome, clutter_outcome) per set (corpus, hard)."""
    return {
        kind: {o: sum(r.get(key) == o for r in rows if r.get("set", "corpus") == kind) for o in OUTCOMES}
        for kind in ("corpus", "hard")
    }


def save(out: Path, rows: list[dict]) -> None:
    atomic_write_json(
        out,
        {
            "corpus": WHEEL,
            "meshes": len(rows),
            "alone": counts(rows, "outcome"),
            "clutter": counts(rows, "clutter_outcome"),
            "rows": rows,
        },
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "ge_drake" / "corpus")
    parser.add_argument("--limit", type=int, default=200, help="meshes to try, in the corpus's order")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--no-clutter", action="store_true", help="each mesh alone only")
    parser.add_argument("--write-mesh-dir", type=Path, default=None, help="write a --mesh-dir of --out's loaded meshes")
    args = parser.parse_args()
    data = fetch_corpus(args.cache)
    if args.write_mesh_dir is not None:
        print(f"{write_mesh_dir(args.write_mesh_dir, data, finished_rows(args.out))} meshes in {args.write_mesh_dir}")
        return
    meshes = corpus_meshes(data)
    chosen = meshes[: args.limit - 7] + meshes[-7:] if args.limit < len(meshes) else meshes  # objects, toys too
    named = [(m, s, corpus_name(m), "corpus") for m, s in chosen]
    named += [(m, 1.0, f"hard/{m.name}", "hard") for m in write_hard_cases(args.cache / "hard")]
    rows = finished_rows(args.out)  # a run stopped early resumes: its rows are kept, not redone
    by_name = {r["mesh"]: r for r in rows}
    for k, (mesh, scale, name, kind) in enumerate(tqdm(named, desc="alone", unit="mesh")):
        if name not in by_name:
            rows.append({**try_mesh(mesh, scale, k, name), "set": kind})
            by_name[name] = rows[-1]
            save(args.out, rows)
    for k, (mesh, scale, name, _) in enumerate(tqdm([] if args.no_clutter else named, desc="clutter", unit="mesh")):
        row = by_name[name]
        if "clutter_outcome" not in row:
            row.update(try_in_clutter(mesh, scale, k) if row["outcome"] == "loaded" else {"clutter_outcome": "skipped"})
            save(args.out, rows)
    print(json.dumps({"alone": counts(rows, "outcome"), "clutter": counts(rows, "clutter_outcome")}))


if __name__ == "__main__":
    main()
