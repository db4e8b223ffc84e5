"""Model files: a zip holding `meta.json` (the network, its world, its training, versions) and
`weights.pt` (the state dict). Loading runs no code from the file: the weights are read with
`torch.load(weights_only=True)`, and anything else inside is refused with a clear error.
"""

from __future__ import annotations

import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from elevnav import __version__
from elevnav.config import WorldConfig, from_dict, to_dict
from elevnav.io import write_bytes_atomic
from elevnav.nets import make_network
from elevnav.policies.value import ValuePolicy

__all__ = ["ModelFileError", "save_model", "load_model", "load_policy", "FORMAT"]

FORMAT = "elevnav-model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file is missing, of the wrong kind, or unsafe to load."""


def save_model(path: str | Path, net: torch.nn.Module, network: str, network_kwargs: dict,
               n_actions: int, world: WorldConfig, extra: dict[str, Any] | None = None) -> None:
    """Write a model file atomically."""
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "network": network,
        "network_kwargs": network_kwargs,
        "n_actions": n_actions,
        "world": to_dict(world),
        "versions": {"elevnav": __version__, "torch": torch.__version__},
        **(extra or {}),
    }
    weights = io.BytesIO()
    torch.save(net.state_dict(), weights)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("meta.json", json.dumps(meta, indent=2))
        zf.writestr("weights.pt", weights.getvalue())
    write_bytes_atomic(Path(path), buf.getvalue())


def load_model(path: str | Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """The network (in eval mode) and metadata of a model file."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path} does not exist")
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            if not {"meta.json", "weights.pt"} <= names:
                raise ModelFileError(f"{path} is a zip but not an elevnav model file "
                                     f"(it holds {sorted(names)[:5]})")
            meta = json.loads(zf.read("meta.json"))
            raw = zf.read("weights.pt")
    except zipfile.BadZipFile:
        raise ModelFileError(f"{path} is not an elevnav model file (not a zip archive)") from None
    except json.JSONDecodeError as err:
        raise ModelFileError(f"{path}: meta.json is not valid JSON ({err})") from None
    if meta.get("format") != FORMAT:
        raise ModelFileError(f"{path}: meta.json format is {meta.get('format')!r}, not {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise ModelFileError(f"{path}: model format version {meta.get('version')} is unsupported")
    try:
        state = torch.load(io.BytesIO(raw), weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as err:
        raise ModelFileError(
            f"{path}: refused to load weights.pt: it holds objects other than tensors, which "
            f"could run code ({str(err).splitlines()[0]})"
        ) from None
    except Exception as err:  # a truncated or corrupt tensor archive
        raise ModelFileError(f"{path}: weights.pt is unreadable ({err})") from None
    net = make_network(meta["network"], **meta.get("network_kwargs", {}))
    try:
        net.load_state_dict(state)
    except (RuntimeError, TypeError) as err:
        raise ModelFileError(f"{path}: weights do not fit a {meta['network']} network: {err}") \
            from None
    net.eval()
    return net, meta


def load_policy(path: str | Path) -> tuple[ValuePolicy, WorldConfig]:
    """The greedy value policy of a model file, and the world it was trained in."""
    net, meta = load_model(path)
    world = from_dict(WorldConfig, meta["world"])
    return ValuePolicy(net, int(meta["n_actions"]), world.discount), world
