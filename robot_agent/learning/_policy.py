"""Policy files: one .npz per learned policy, with a kind tag and its parameters as JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT_POLICIES = {
    "lazyq": POLICY_DIR / "lazyq.npz",
    "vqql": POLICY_DIR / "vqql-2attr-16.npz",
}
FORMAT_VERSION = 1


class PolicyError(ValueError):
    """A policy file that is missing, of the wrong kind or malformed."""


def save_policy(path: str | Path, kind: str, params: dict, **arrays: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({"kind": kind, "format": FORMAT_VERSION, "params": params}, sort_keys=True)
    with open(path, "wb") as f:  # a file object keeps numpy from appending .npz to the name
        np.savez_compressed(f, meta=np.array(meta), **{k: np.asarray(v) for k, v in arrays.items()})
    return path


def load_policy(path: str | Path, kind: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(params, arrays) of a policy of the expected kind."""
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"policy file {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, ValueError, KeyError) as e:
        raise PolicyError(f"policy file {str(path)!r} is not a policy (.npz with meta): {e}") from e
    if meta.get("kind") != kind:
        raise PolicyError(f"policy file {str(path)!r} holds a {meta.get('kind')!r} policy, expected {kind!r}")
    if meta.get("format") != FORMAT_VERSION:
        raise PolicyError(f"policy file {str(path)!r} has format {meta.get('format')!r}, expected {FORMAT_VERSION}")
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
