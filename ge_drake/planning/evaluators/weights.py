"""Evaluator weights on disk: DIR/model.safetensors and DIR/card.json beside it.

The card: architecture and its arguments, primitive, input scaling, the dataset's manifest hash,
epochs, validation metrics, the command that trained it, the weights' dtype, parameter count
and the SHA-256 of model.safetensors (so that a card always says which file it describes). A missing,
truncated or mismatched file is an `EvaluatorError` whose one line names it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save

from ge_drake.core.files import atomic_write_bytes, atomic_write_json
from ge_drake.planning.evaluators.nets import ARCHITECTURES, HEIGHT_SCALE_M, parameter_count

WEIGHTS_FILE, CARD_FILE = "model.safetensors", "card.json"
CARD_FORMAT = "ge_drake.evaluator/1"


class EvaluatorError(ValueError):
    """Bad evaluator weights; the message names the file."""


def manifest_hash(data_dir: Path) -> str:
    return hashlib.sha256((Path(data_dir) / "manifest.json").read_bytes()).hexdigest()[:16]


def make_net(card: dict[str, Any]) -> torch.nn.Module:
    kind = card.get("architecture")
    if kind not in ARCHITECTURES:
        raise EvaluatorError(f"card.json: architecture {kind!r}; expected one of {sorted(ARCHITECTURES)}")
    try:
        return ARCHITECTURES[kind](**card.get("arguments", {}))
    except TypeError as error:
        raise EvaluatorError(
            f"card.json: arguments {card.get('arguments')} do not fit the {kind} architecture ({error})"
        ) from None


def save_weights(directory: Path, net: torch.nn.Module, card: dict[str, Any], *, half: bool = False) -> None:
    """Writes the weights (fp16 when `half`: the card says so) and the card, atomically."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    state = {k: (v.half() if half and v.is_floating_point() else v).contiguous() for k, v in net.state_dict().items()}
    weights = save(state)
    atomic_write_bytes(directory / WEIGHTS_FILE, weights)
    atomic_write_json(
        directory / CARD_FILE,
        {
            "format": CARD_FORMAT,
            "height_scale_m": HEIGHT_SCALE_M,
            **card,
            "dtype": "float16" if half else "float32",
            "parameters": parameter_count(net),
            "weights_sha256": hashlib.sha256(weights).hexdigest(),
        },
    )


def load_weights(directory: Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """(the network in eval mode, in float32, and its card)."""
    directory = Path(directory)
    card_path, weights_path = directory / CARD_FILE, directory / WEIGHTS_FILE
    for path in (card_path, weights_path):
        if not path.is_file():
            raise EvaluatorError(
                f"{path}: not found; expected an evaluator's {WEIGHTS_FILE} and {CARD_FILE} "
                f"(python -m ge_drake.train writes them)"
            )
    try:
        card = json.loads(card_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise EvaluatorError(
            f"{card_path}: not valid JSON ({error.__class__.__name__}); expected an evaluator card"
        ) from None
    if not isinstance(card, dict) or card.get("format") != CARD_FORMAT:
        raise EvaluatorError(f"{card_path}: not a {CARD_FORMAT} card")
    net = make_net(card)
    try:
        state = load_file(str(weights_path))
    except (SafetensorError, OSError, ValueError) as error:
        raise EvaluatorError(f"{weights_path}: unreadable weights ({str(error).splitlines()[0][:120]})") from None
    expected = net.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    wrong = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or wrong:
        what = (f"{len(missing)} missing" if missing else "") or (
            f"{len(unexpected)} unexpected" if unexpected else f"shape of {wrong[0]}"
        )
        raise EvaluatorError(
            f"{weights_path}: does not fit the {card['architecture']} architecture of its card "
            f"({what} tensors); expected the weights it was trained with"
        )
    net.load_state_dict({k: v.to(expected[k].dtype) for k, v in state.items()})
    return net.eval(), card
