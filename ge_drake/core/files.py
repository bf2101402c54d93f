"""Files: atomic writes (a crash never leaves a half-written file behind) and pose records."""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.math import RigidTransform, RollPitchYaw

from ge_drake.core.signals import naming

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # ge_drake/
REPOSITORY_DIR = PACKAGE_DIR.parent
MODELS_DIR = REPOSITORY_DIR / "models"  # the arm, gripper and block models, and the shipped weights


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """`data` as the file at `path`, whole or not at all (a temporary file beside it, renamed).
    A failed write (a full disk) raises an OSError naming `path` (`signals.naming`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            try:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            except OSError as error:
                raise naming(error, path) from None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_save_figure(path: str | Path, figure, **savefig_args: Any) -> None:
    """A matplotlib figure as a PNG, atomically."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", **savefig_args)
    atomic_write_bytes(path, buffer.getvalue())


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: str | Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


# numpy.savez stamps each member with the time it was written; a fixed stamp makes the same
# arrays the same bytes, so two runs of one seed can be compared file by file.
NPZ_MEMBER_TIME = (1980, 1, 1, 0, 0, 0)


def atomic_save_npz(path: str | Path, **arrays: np.ndarray) -> None:
    """Arrays as a compressed .npz (what `numpy.savez_compressed` writes, `numpy.load` reads),
    atomically and reproducibly."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            member = zipfile.ZipInfo(f"{name}.npy", date_time=NPZ_MEMBER_TIME)
            member.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(member, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(array), allow_pickle=False)
    atomic_write_bytes(path, buffer.getvalue())


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def pose_record(X: RigidTransform) -> dict[str, Any]:
    """A pose as JSON: xyz (m), roll-pitch-yaw (rad) and the quaternion (w, x, y, z)."""
    q = X.rotation().ToQuaternion()
    return {
        "xyz": [float(v) for v in X.translation()],
        "rpy": [float(v) for v in RollPitchYaw(X.rotation()).vector()],
        "quaternion_wxyz": [q.w(), q.x(), q.y(), q.z()],
    }


# LibYAML's C loader and dumper where PyYAML was built with it (the wheels are): the pure-Python
# ones took about 5 s each way for one exported action's ROS 2 trajectory (5000 points), most
# of `plan`'s 10 s. The same safe subset of YAML either way.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def yaml_text(data: Any) -> str:
    """`data` as safe YAML, keys in their order (yaml.safe_dump, through LibYAML when present)."""
    return yaml.dump(data, Dumper=_SAFE_DUMPER, sort_keys=False)


def yaml_data(text: str) -> Any:
    """yaml.safe_load, through LibYAML when present."""
    return yaml.load(text, Loader=_SAFE_LOADER)
