"""Makes tests/data/mesh_cache: the convex pieces of the five test meshes at their scales in
meshes/meshes.yaml (and of hard_meshes/, by its meshes.yaml), as `ge_drake.core.meshes.load_mesh_pieces` caches them. The tests copy this
folder into their scratch cache (tests/conftest.py), so that a fresh machine does not run
CoACD on the five meshes in every process that loads them; one test still decomposes a mesh
in an empty cache. Run it again after a change to the pieces' recipe (`DECOMPOSITION_VERSION`).

    python tests/data/make_mesh_cache.py
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
MESHES, OUT = HERE / "meshes", HERE / "mesh_cache"
FOLDERS = (MESHES, HERE / "hard_meshes")


def main() -> int:
    scratch = Path(tempfile.mkdtemp(prefix="ge_drake_mesh_cache_"))
    os.environ["GE_DRAKE_CACHE"] = str(scratch)
    from ge_drake.core.meshes import load_mesh_pieces  # reads GE_DRAKE_CACHE at each call

    for folder in FOLDERS:
        for name, scale in sorted(yaml.safe_load((folder / "meshes.yaml").read_text()).items()):
            cache_one(load_mesh_pieces, folder, name, scale)
    shutil.rmtree(OUT, ignore_errors=True)
    shutil.copytree(scratch / "meshes", OUT)
    shutil.rmtree(scratch)
    return 0


def cache_one(load_mesh_pieces, folder: Path, name: str, scale: float) -> None:
    made = load_mesh_pieces(folder / name, scale)
    meta = json.loads((made.cache_dir / "meta.json").read_text())
    meta["source"] = f"tests/data/{folder.name}/{name}"  # not this machine's absolute path
    (made.cache_dir / "meta.json").write_text(json.dumps(meta, indent=1))
    print(f"{name}@{scale:g}: {made.method}, {len(made.pieces)} pieces, {made.seconds:.1f} s")


if __name__ == "__main__":
    raise SystemExit(main())
