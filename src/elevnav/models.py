"""Model files: a zip holding `meta.json` (the network, its world, its training, versions) and
`weights.pt` (the state dict). Loading runs no code from the file: the weights are read with
`torch.load(weights_only=True)`, and anything else inside is refused with a clear error.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import zipfile
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from elevnav import __version__
from elevnav.config import ConfigError, override, to_dict
from elevnav.errors import NonFiniteError
from elevnav.io import write_bytes_atomic
from elevnav.policies.value import ValuePolicy
from elevnav.world.config import WorldConfig, saved_world
from elevnav.world.geometry import N_MOVES

if TYPE_CHECKING:  # PyTorch only to save and load networks: ModelFileError needs none
    import torch

__all__ = [
    "ModelFileError",
    "save_model",
    "load_model",
    "load_policy",
    "decision_of",
    "apply_decision",
    "set_decision",
    "FORMAT",
]

FORMAT = "elevnav-model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file is missing, of the wrong kind, or unsafe to load."""


def save_model(
    path: str | Path,
    net: torch.nn.Module,
    network: str,
    network_kwargs: dict,
    n_actions: int,
    world: WorldConfig,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write a model file atomically; a network with a non-finite weight is refused."""
    import torch

    from elevnav.nets import first_nonfinite

    bad = first_nonfinite(net)
    if bad is not None:
        raise NonFiniteError(f"refusing to write {path}: weight {bad}")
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
    meta["weights_sha256"] = hashlib.sha256(weights.getvalue()).hexdigest()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("meta.json", json.dumps(meta, indent=2))
        zf.writestr("weights.pt", weights.getvalue())
    write_bytes_atomic(Path(path), buf.getvalue())


LEGACY = frozenset(
    {  # models/full/*, and docs/experiments' e5 and e8 seed-0 files
        "24f2a7123d722f2838db253578748328442237d9b4658ed9ab06bc9475a09585",
        "aafa0e871b44532f9d5e7992497c77b81eb59a90371d60b891d365d02421bbd2",
        "cc3161145b6f571256b90efbc884a8909af27ba8b099f1f9284915025610d4a2",
        "14af1a33da6808170f017c184a487ad88b7bd66ac9503ad40da910796700ba09",
        "150dde6d03d187e31f0884305640980709ff0b776a9945fd6d62963996972233",
        "0e478c7f3c846c26f326232fffb8c19569be975c771926af3cea58b0c569df99",
        "beddbfab428646183fa0662bbd3c137ad0cfaa6f101add805558d48ed4ae1f1e",
        "96b6dac6f8a025c1e1a19fc2263a52191cb75efafeeccd97ddd9e84a08efddf3",
    }
)
"""The SHA-256 of the whole file of each model this project shipped before model files
recorded their weights' SHA-256 (`weights_sha256`): the only files loaded without one (their
SHA-256 is what their results cite, so they are kept as they are)."""
MEMBER_LIMITS = {"meta.json": 1 << 20, "weights.pt": 1 << 28}
"""The most bytes a model file's members may unpack to (checked before any is read)."""


def load_model(path: str | Path) -> tuple[torch.nn.Module, dict[str, Any]]:
    """The network (in eval mode) and metadata of a model file."""
    import torch

    from elevnav.nets import first_nonfinite, make_network

    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path} does not exist")
    data = path.read_bytes()
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            names = set(zf.namelist())
            if not {"meta.json", "weights.pt"} <= names:
                raise ModelFileError(
                    f"{path} is a zip but not an elevnav model file (it holds {sorted(names)[:5]})"
                )
            for name, limit in MEMBER_LIMITS.items():
                size = zf.getinfo(name).file_size
                if size > limit:
                    raise ModelFileError(
                        f"{path}: {name} would unpack to {size} bytes (more than {limit}): "
                        f"not an elevnav model file"
                    )
            meta = json.loads(zf.read("meta.json"))
            raw = zf.read("weights.pt")
    except zipfile.BadZipFile as err:
        raise ModelFileError(f"{path} is not an elevnav model file or is damaged ({err})") from None
    except (zlib.error, EOFError) as err:
        raise ModelFileError(f"{path} is damaged: it does not decompress ({err})") from None
    except json.JSONDecodeError as err:
        raise ModelFileError(f"{path}: meta.json is not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise ModelFileError(f"{path}: meta.json holds a {type(meta).__name__}, not an object")
    if meta.get("format") != FORMAT:
        raise ModelFileError(f"{path}: meta.json format is {meta.get('format')!r}, not {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise ModelFileError(
            f"{path}: model format version {meta.get('version')!r} is unsupported "
            f"(this elevnav reads version {VERSION!r})"
        )
    digest = meta.get("weights_sha256")
    if digest is None and hashlib.sha256(data).hexdigest() not in LEGACY:
        raise ModelFileError(
            f"{path}: meta.json has no weights_sha256, so its weights cannot be checked "
            f"(only the models shipped before it was recorded load without one)"
        )
    if digest is not None and digest != hashlib.sha256(raw).hexdigest():
        raise ModelFileError(f"{path} is damaged: weights.pt does not match its SHA-256")
    try:
        state = torch.load(io.BytesIO(raw), weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as err:
        raise ModelFileError(
            f"{path}: refused to load weights.pt: it holds objects other than tensors, which "
            f"could run code ({str(err).splitlines()[0]})"
        ) from None
    except Exception as err:  # a truncated or corrupt tensor archive
        raise ModelFileError(f"{path}: weights.pt is unreadable ({err})") from None
    missing = [k for k in ("network", "n_actions", "world") if k not in meta]
    if missing:
        raise ModelFileError(f"{path}: meta.json lacks {', '.join(missing)}")
    if meta["n_actions"] not in (N_MOVES, 2 * N_MOVES):
        raise ModelFileError(
            f"{path}: meta.json n_actions = {meta['n_actions']!r}, not {N_MOVES} or {2 * N_MOVES}"
        )
    train = meta.get("train")
    config = train.get("config") if isinstance(train, dict) else None
    beep = config.get("beep") if isinstance(config, dict) else None
    if isinstance(beep, bool) and meta["n_actions"] != (2 * N_MOVES if beep else N_MOVES):
        raise ModelFileError(
            f"{path}: meta.json n_actions = {meta['n_actions']} but its training had "
            f"beep = {str(beep).lower()}: the file was edited"
        )
    kwargs = meta.get("network_kwargs", {})
    if not isinstance(kwargs, dict):
        raise ModelFileError(f"{path}: meta.json network_kwargs is not an object")
    try:
        net = make_network(meta["network"], **kwargs)
        net.load_state_dict(state)
    except (RuntimeError, TypeError, ValueError) as err:
        raise ModelFileError(
            f"{path}: weights do not fit a {meta['network']} network: {err}"
        ) from None
    bad = first_nonfinite(net)
    if bad is not None:
        raise ModelFileError(f"{path}: weight {bad}: refusing a non-finite model")
    net.eval()
    return net, meta


def load_policy(path: str | Path, shield: bool = True) -> tuple[ValuePolicy, WorldConfig]:
    """The greedy value policy of a model file (with or without the safety shield, see
    ValuePolicy; with the beep gate where it was trained with one), and the world it was
    trained in."""
    net, meta = load_model(path)
    try:
        world = saved_world(meta["world"], f"{Path(path).name} world")
    except ValueError as err:
        raise ModelFileError(f"{path}: {err}") from None
    gate = trained_gate(meta)
    policy = ValuePolicy(net, int(meta["n_actions"]), world.discount, shield=shield, beep_gate=gate)
    policy.trained_world = world
    apply_decision(policy, world, decision_of(meta, str(path)))
    return policy, world


DECISION = {
    "lookahead_model": "exact",
    "shield_margin": 0.0,
    "shield_hold": False,
    "lookahead": 1,
    "beam": None,
    "model_set": [],
}
"""A model's own decision rule (`decision` in its metadata) and what a file without one means:
the paper's (the simulator's lookahead one step ahead, every action, no margin). With
`shield_hold` the shield, where no action keeps the margin, keeps the widest gap any does
(`ValuePolicy`). `lookahead`
> 1 searches that many steps deep over the `beam` best actions per level (`ValuePolicy.search`;
None: every action). `model_set` (`key=value` strings) changes the world an observed lookahead
predicts from the file's world (E31: `reward_collision=-2.5`, a collision dearer than a
timeout). The beep gate is its training's."""


def decision_of(meta: dict, where: str) -> dict[str, Any]:
    """The decision rule a model file's (or export's) metadata records, checked."""
    from elevnav.policies.crowd_model import CROWD_MODELS

    rule = meta.get("decision", {})
    if not isinstance(rule, dict):
        raise ModelFileError(f"{where}: metadata decision is not an object")
    unknown = sorted(set(rule) - set(DECISION))
    if unknown:
        raise ModelFileError(f"{where}: metadata decision has unknown key {unknown[0]!r}")
    out = {**DECISION, **rule}
    if out["lookahead_model"] not in CROWD_MODELS:
        raise ModelFileError(
            f"{where}: metadata decision.lookahead_model = {out['lookahead_model']!r} is not "
            f"one of {list(CROWD_MODELS)}"
        )
    margin = out["shield_margin"]
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not 0 <= margin < 1e3:
        raise ModelFileError(
            f"{where}: metadata decision.shield_margin = {margin!r} is not a number >= 0"
        )
    out["shield_margin"] = float(margin)
    if not isinstance(out["shield_hold"], bool):
        raise ModelFileError(
            f"{where}: metadata decision.shield_hold = {out['shield_hold']!r} is not true or false"
        )
    for key, least in (("lookahead", 1), ("beam", 1)):
        v = out[key]
        if (v is not None or key == "lookahead") and (
            isinstance(v, bool) or not isinstance(v, int) or not least <= v <= 64
        ):
            what = "an integer 1..64" + (" or null (every action)" if key == "beam" else "")
            raise ModelFileError(f"{where}: metadata decision.{key} = {v!r} is not {what}")
    changes = out["model_set"]
    if not isinstance(changes, list) or not all(isinstance(c, str) and "=" in c for c in changes):
        raise ModelFileError(
            f"{where}: metadata decision.model_set = {changes!r} is not a list of key=value"
        )
    if changes and out["lookahead_model"] == "exact":
        raise ModelFileError(
            f"{where}: metadata decision.model_set changes the world an observed lookahead "
            "predicts, but lookahead_model is exact (it steps the simulator's)"
        )
    out["model_set"] = list(changes)
    return out


def set_decision(source: str | Path, target: str | Path, rule: dict[str, Any]) -> None:
    """Write model file `source` to `target` (atomically; the same network, world and
    training record) with `rule` as its own decision rule (checked as `decision_of`)."""
    net, meta = load_model(source)
    checked = decision_of({"decision": rule}, "decision")
    world = saved_world(meta["world"], f"{Path(source).name} world")
    try:
        override(world, checked["model_set"])
    except ConfigError as err:
        raise ModelFileError(f"decision.model_set: {err}") from None
    own = {"format", "version", "network", "network_kwargs", "n_actions", "world", "versions"}
    extra = {k: v for k, v in meta.items() if k not in own and k != "weights_sha256"}
    kwargs = meta.get("network_kwargs", {})
    extra["decision"] = checked
    save_model(target, net, meta["network"], kwargs, int(meta["n_actions"]), world, extra)


def apply_decision(policy: ValuePolicy, world: WorldConfig, rule: dict[str, Any]) -> None:
    """Make `policy` decide by a model's rule (`decision_of`): its search, its shield's
    margin and its crowd model (an observed lookahead predicts the model's own `world`)."""
    from elevnav.world.dynamics import World

    try:
        policy.search(rule["lookahead"], rule["beam"])
    except ValueError as err:
        raise ModelFileError(f"metadata decision: {err}") from None
    policy.shield_margin = rule["shield_margin"]
    policy.shield_hold = rule["shield_hold"]
    changes = tuple(rule["model_set"])
    if rule["lookahead_model"] == "exact":
        model = None
    else:
        try:
            model = World(override(world, list(changes)))
        except ConfigError as err:
            raise ModelFileError(f"metadata decision.model_set: {err}") from None
    policy.predict(rule["lookahead_model"], model)
    policy.model_set = changes


def trained_gate(meta: dict) -> bool:
    """Whether a model file's metadata says it was trained with the beep gate (so acts with it)."""
    train = meta.get("train", {})
    config = train.get("config", {}) if isinstance(train, dict) else None
    if not isinstance(config, dict):
        raise ModelFileError("meta.json train.config is not an object")
    gate = config.get("beep_gate", False)
    if not isinstance(gate, bool):
        raise ModelFileError(f"meta.json train.config.beep_gate = {gate!r} is not true or false")
    return gate
