#!/usr/bin/env python3
"""atheris target of the scene loader (scene.load_scene and the validation it runs).

The contract under test: any bytes as a scene file give a validated Scene or the project's
SceneError, never another exception, a crash or a hang (tools/run_fuzz.sh passes -timeout). The
file sits in a folder with a small model, `model.bpt`, so that the fuzzer can reach the objects'
loading through a name it finds in the corpus. Run by tests/fuzz/run.py; arguments are libFuzzer's.
An executable, with .venv/bin first on PATH: libFuzzer's -merge starts it again as argv[0].
"""
import importlib
import json
import os
import pkgutil
import random
import sys
import tempfile
import warnings

import atheris
import numpy  # noqa: F401 (imported before the instrumentation: its coverage is not ours)

import cylinderlight

# Coverage of the engine's own modules, each (its loader imports some lazily, and which module
# holds what changes): every module of the package, imported instrumented.
with atheris.instrument_imports(include=["cylinderlight"]):
    for module in pkgutil.iter_modules(cylinderlight.__path__):
        importlib.import_module("cylinderlight." + module.name)
from cylinderlight import scene as scenemod

# One bilinear patch and one bicubic one (the .bpt text format, docs/scene_format.md).
MODEL = "2\n1 1\n0 0 0\n0 1 0\n1 0 0\n1 1 0\n3 3\n" + "".join(
    f"{i / 3} {j / 3} {0.1 * (i % 2)}\n" for i in range(4) for j in range(4))
FOLDER = tempfile.mkdtemp(prefix="cylinderlight-fuzz-scene-")
SCENE = os.path.join(FOLDER, "scene.json")
with open(os.path.join(FOLDER, "model.bpt"), "w") as f:
    f.write(MODEL)


# What a node of a scene's JSON tree may become: each class of the campaign's hostile values.
HOSTILE = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, 0, -1, 1, 2, 0.5, 1e-9,
           10 ** 400, 2 ** 31, 100000, True, None, "", "m", "mm", "paper", "model.bpt", "../x",
           [], {}, [0, 0, 0], [1, 0, 0], [0, 0, 1], [[0, 0, 0]] * 4, {"fit": "tunnel"}]


def _nodes(tree, path=()):
    """Every (container, key) of the tree, depth first."""
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) \
        if isinstance(tree, list) else ()
    for k, v in items:
        yield tree, k
        yield from _nodes(v, path + (k,))


def mutate(data, max_size, seed):
    """A structure-aware mutation: most inputs that parse as JSON have one node replaced, removed,
    copied or grown (a scene key, a list item, a number), so that the loader's checks deep in the
    tree are reached; the rest take libFuzzer's byte mutations."""
    rng = random.Random(seed)
    try:
        tree = json.loads(data)
    except (ValueError, RecursionError):
        tree = None
    if not isinstance(tree, (dict, list)) or rng.random() < 0.2:
        return atheris.Mutate(data, max_size)
    nodes = list(_nodes(tree))
    if not nodes:
        return atheris.Mutate(data, max_size)
    parent, key = rng.choice(nodes)
    op = rng.random()
    if op < 0.5:
        parent[key] = rng.choice(HOSTILE)
    elif op < 0.65:
        del parent[key]
    elif op < 0.8 and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
        try:
            parent[key] = parent[key] * rng.choice([-1, 10, 1e3, 1e-3, 1e100]) + rng.choice([0, 1])
        except OverflowError:  # an integer beyond floats
            parent[key] = -parent[key]
    elif isinstance(parent, list):
        parent.append(parent[key])
    else:
        parent[rng.choice(sorted(scenemod.TOP_KEYS) + ["frame", "rows", "x"])] = parent[key]
    out = json.dumps(tree).encode()
    return out if len(out) <= max_size else atheris.Mutate(data, max_size)


def test_one_input(data):
    with open(SCENE, "wb") as f:
        f.write(data)
    try:
        scenemod.load_scene(SCENE)
    except scenemod.SceneError:
        pass


def main():
    warnings.simplefilter("ignore")  # the loader's warnings are its business, not a failure
    atheris.Setup(sys.argv, test_one_input, custom_mutator=mutate)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
