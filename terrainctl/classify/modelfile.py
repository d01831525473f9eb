"""Classifier model files: one versioned JSON document of plain data, never a pickle.

Layout: {"schema": "terrainctl.classifier", "version": 1, "method": ..., "labels": [...],
"features": {feature definition}, "tunables": {...}, "provenance": {...}, "params": {estimator
parameters as lists of numbers}, "sha256": ...}. The checksum is the SHA-256 of the canonical
JSON (sorted keys, no spaces) of everything but the checksum itself, so a damaged or truncated
file is refused instead of silently classifying with altered numbers. The checksum detects
accidents, not tampering: anyone can recompute it. What keeps an edited file from doing harm is
the full schema check (classify/modelschema.py: types, shapes, ranges, sizes, method and
estimator agreeing), the byte and nesting limits applied before parsing (io/jsondoc.py), and
that a model file is plain data, never code.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ..errors import ModelFileError
from ..formatting import value_text
from ..io.atomic import write_text_atomic

SCHEMA = "terrainctl.classifier"
VERSION = 1
METHODS = ("vibration", "tic", "mcr", "svm", "logistic", "ensemble")
REQUIRED = ("schema", "version", "method", "labels", "features", "tunables", "provenance", "params", "sha256")


def _canonical(doc: dict[str, Any]) -> bytes:
    body = {k: v for k, v in doc.items() if k != "sha256"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def seal(doc: dict[str, Any]) -> dict[str, Any]:
    out = {"schema": SCHEMA, "version": VERSION, **{k: v for k, v in doc.items() if k not in ("schema", "version", "sha256")}}
    out["sha256"] = hashlib.sha256(_canonical(out)).hexdigest()
    return out


def save_model_doc(path: str | Path, doc: dict[str, Any]) -> dict[str, Any]:
    sealed = seal(doc)
    write_text_atomic(path, json.dumps(sealed, sort_keys=True, allow_nan=False) + "\n")
    return sealed


def validate_doc(doc: Any, where: str) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise ModelFileError(f"{where}: not a terrainctl classifier model (not a JSON object)")
    if doc.get("schema") != SCHEMA:
        raise ModelFileError(f"{where}: not a terrainctl classifier model (schema {value_text(doc.get('schema'))}, "
                             f"expected {SCHEMA!r})")
    if doc.get("version") != VERSION or type(doc.get("version")) is not int:
        raise ModelFileError(f"{where}: unsupported model version {value_text(doc.get('version'))} (this terrainctl reads {VERSION})")
    missing = [k for k in REQUIRED if k not in doc]
    if missing:
        raise ModelFileError(f"{where}: model file lacks {', '.join(missing)}")
    if doc["method"] not in METHODS:
        raise ModelFileError(f"{where}: unknown classifier method {value_text(doc['method'])}")
    try:
        digest = hashlib.sha256(_canonical(doc)).hexdigest()
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"{where}: model content is not plain JSON data ({exc})") from None
    if digest != doc["sha256"]:
        raise ModelFileError(f"{where}: checksum mismatch: the model file was modified or damaged")
    from .modelschema import validate_classifier   # pydantic: loaded only to read a model
    validate_classifier(doc, where)
    if not isinstance(doc["labels"], list) or not all(isinstance(x, str) for x in doc["labels"]):
        raise ModelFileError(f"{where}: labels must be a list of strings")
    for key in ("features", "tunables", "provenance", "params"):
        if not isinstance(doc[key], dict):
            raise ModelFileError(f"{where}: {key} must be an object")
    return doc


def load_model_doc(path: str | Path) -> dict[str, Any]:
    from ..io.jsondoc import read_json_document
    doc = read_json_document(path, "model file", ModelFileError)
    return validate_doc(doc, str(path))
