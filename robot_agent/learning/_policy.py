"""Policy files: one .npz per learned policy, with a JSON header.

The header (array ``meta``) names the method (``kind``: lazyq, vqql or forces), the
format version, the training parameters, the training seed and the scenario
trained on. ``load_policy`` checks all of it, and the arrays' shapes, before a
controller is built: a missing, truncated, corrupt or mismatched file raises
``PolicyError`` (a ValueError) naming the file and what is wrong, and nothing
is half-loaded.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT_POLICIES = {
    "lazyq": POLICY_DIR / "lazyq.npz",
    "vqql": POLICY_DIR / "vqql-2attr-16.npz",
    "forces": POLICY_DIR / "forces-cem.npz",
}
FORMAT_VERSION = 1
METHODS = ("lazyq", "vqql", "forces")


class PolicyError(ValueError):
    """A policy file that is missing, of the wrong kind, truncated or malformed."""


def save_policy(path: str | Path, kind: str, params: dict, seed: int | None = None, scenario: str = "",
                **arrays: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {"kind": kind, "format": FORMAT_VERSION, "params": params}
    if seed is not None:
        header["seed"] = int(seed)
    if scenario:
        header["scenario"] = scenario
    meta = json.dumps(header, sort_keys=True)
    with open(path, "wb") as f:  # a file object keeps numpy from appending .npz to the name
        np.savez_compressed(f, meta=np.array(meta), **{k: np.asarray(v) for k, v in arrays.items()})
    return path


def read_header(path: str | Path) -> dict:
    """The JSON header alone (kind, format, params, seed, scenario)."""
    return _read(Path(path))[0]


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    if not path.is_file():
        raise PolicyError(f"policy file {str(path)!r} does not exist")
    if not zipfile.is_zipfile(path):  # else numpy's own error advises allow_pickle, which is never right here
        raise PolicyError(f"policy file {str(path)!r} is not a readable policy: not a whole .npz file "
                          f"(truncated or corrupt?)")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise PolicyError(f"policy file {str(path)!r} is not a readable policy (.npz with a meta header; "
                          f"truncated or corrupt?): {e}") from e
    if not isinstance(meta, dict) or not isinstance(meta.get("params", {}), dict):
        raise PolicyError(f"policy file {str(path)!r}: its header is not a JSON object with a params object")
    return meta, arrays


def _require(path: Path, arrays: dict, names: tuple[str, ...]) -> None:
    missing = [n for n in names if n not in arrays]
    if missing:
        raise PolicyError(f"policy file {str(path)!r} lacks the array(s) {', '.join(missing)}")


def _check_lazyq(path: Path, arrays: dict) -> None:
    if "followers" not in arrays:  # format of a single run: situations s(0..N), observed counts
        _require(path, arrays, ("situations", "actions", "observed"))
        s, a, o = arrays["situations"], arrays["actions"], arrays["observed"]
        if s.ndim != 2 or a.shape != (len(s) - 1,) or o.shape != (len(s),):
            raise PolicyError(f"policy file {str(path)!r}: run arrays of inconsistent shapes "
                              f"{s.shape}, {a.shape}, {o.shape}")
        return
    _require(path, arrays, ("situations", "actions", "followers", "utilities"))
    s, a, f, u = (arrays[k] for k in ("situations", "actions", "followers", "utilities"))
    if s.ndim != 2 or f.shape != s.shape or a.shape != (len(s),) or u.shape != (len(s),):
        raise PolicyError(f"policy file {str(path)!r}: memory arrays of inconsistent shapes "
                          f"situations {s.shape}, followers {f.shape}, actions {a.shape}, utilities {u.shape}")


def _check_vqql(path: Path, meta: dict, arrays: dict) -> None:
    _require(path, arrays, ("codebook", "q_values"))
    codebook, q = arrays["codebook"], arrays["q_values"]
    attributes = meta.get("params", {}).get("attributes")
    if attributes not in (2, 6):
        raise PolicyError(f"policy file {str(path)!r}: header attributes {attributes!r}; expected 2 or 6")
    if codebook.ndim != 2 or codebook.shape[1] != attributes:
        raise PolicyError(f"policy file {str(path)!r}: the header says {attributes} attributes but the codebook "
                          f"has shape {codebook.shape}")
    if q.ndim != 2 or q.shape[0] != len(codebook):
        raise PolicyError(f"policy file {str(path)!r}: q_values of shape {q.shape} for {len(codebook)} states")
    if "visits" in arrays and arrays["visits"].shape != q.shape:
        raise PolicyError(f"policy file {str(path)!r}: visits of shape {arrays['visits'].shape}, q_values {q.shape}")


def _check_forces(path: Path, meta: dict, arrays: dict) -> None:
    """A policy-search result: the controller_params a learned-forces controller runs, which must be
    valid A-CMOMMT parameters, and the training curve."""
    from robot_agent.controllers._cmommt import FORCE_PARAMS, resolve_params

    from .force_family import CURVE_COLUMNS

    params = meta.get("params", {})
    cp = params.get("controller_params")
    if not isinstance(cp, dict) or not cp:
        raise PolicyError(f"policy file {str(path)!r}: header has no controller_params object")
    walls = {"arena_radius", "wall_margin"} & set(cp)
    if walls:
        raise PolicyError(f"policy file {str(path)!r}: controller_params sets {', '.join(sorted(walls))}, "
                          f"which belong to the scenario, not to a policy")
    try:
        p = resolve_params("learned-forces", cp, FORCE_PARAMS)
    except ValueError as e:
        raise PolicyError(f"policy file {str(path)!r}: bad controller_params: {e}") from None
    for names in (("do1", "do2", "do3"), ("dr1", "dr2")):
        vals = [p[n] for n in names]
        if None in vals or not (vals[0] > 0 and all(a < b for a, b in zip(vals, vals[1:]))):
            raise PolicyError(f"policy file {str(path)!r}: controller_params need 0 < "
                              f"{' < '.join(names)}, got {dict(zip(names, vals))}")
    _require(path, arrays, ("curve",))
    curve = arrays["curve"]
    if curve.ndim != 2 or curve.shape[1] != len(CURVE_COLUMNS) or params.get("curve_columns") != list(CURVE_COLUMNS):
        raise PolicyError(f"policy file {str(path)!r}: training curve of shape {curve.shape} and columns "
                          f"{params.get('curve_columns')!r}; expected (generations, {len(CURVE_COLUMNS)}) "
                          f"with columns {list(CURVE_COLUMNS)}")


def load_policy(path: str | Path, kind: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(params, arrays) of a checked policy of the expected kind; PolicyError otherwise."""
    path = Path(path)
    meta, arrays = _read(path)
    if meta.get("kind") != kind:
        raise PolicyError(f"policy file {str(path)!r} holds a {meta.get('kind')!r} policy, expected {kind!r}")
    if meta.get("format") != FORMAT_VERSION:
        raise PolicyError(f"policy file {str(path)!r} has format {meta.get('format')!r}, expected {FORMAT_VERSION}")
    if kind == "lazyq":
        _check_lazyq(path, arrays)
    elif kind == "vqql":
        _check_vqql(path, meta, arrays)
    elif kind == "forces":
        _check_forces(path, meta, arrays)
    return dict(meta.get("params", {})), arrays


def resolve_policy_path(kind: str, policy_path: str | Path | None, attributes: int | None = None) -> Path:
    """The given file, or the shipped default for the kind (vqql: by attribute count)."""
    if policy_path:
        return Path(policy_path)
    if kind == "vqql" and attributes == 6:
        return POLICY_DIR / "vqql-6attr-2048.npz"
    if kind not in DEFAULT_POLICIES:
        raise PolicyError(f"no shipped policy for controller {kind!r}; allowed: {', '.join(DEFAULT_POLICIES)}")
    return DEFAULT_POLICIES[kind]
