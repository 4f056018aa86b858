"""Child process that parses one C3D file with ezc3d: ``python -P _c3d_worker.py FILE OUT LIMIT``.

ezc3d is C++: some corrupt files crash it (SIGSEGV) or make it allocate without bound, which
would take the whole tool down. :func:`tcpe_cli.io.c3d.read_c3d` therefore runs this script
in a child process with a time limit and turns whatever happens into an error naming the file.

The script is run by its path, not as ``-m tcpe_cli.io...``, so that it imports only ezc3d
and numpy, not the tool's packages (pandas...): a child costs the interpreter start and those
two imports. It copies what ezc3d returns, uninterpreted, into one raw ``.npy`` file per array
in the folder OUT (:data:`ARRAYS`; the parent maps the two large ones instead of reading them):

    points     (3, n_points, n_frames) float32, as ezc3d gives them (NaN where invalid)
    residuals  (n_points, n_frames) float32
    labels     POINT:LABELS, LABELS2, LABELS3... joined, str
    units      POINT:UNITS, str (absent: empty)
    rate       POINT:RATE, float (absent: empty)
    kinds      (n, 2) str: (parameter, label) for each label that POINT:ANGLES, FORCES, MOMENTS,
               POWERS, SCALARS, REACTIONS and MODELED_MARKERS list (:data:`KIND_PARAMETERS`)

If ezc3d raises, it writes ``"<ExceptionType>: <message>"`` to ``OUT/error.txt`` and exits with
:data:`EXIT_REJECTED`; if it runs out of memory (LIMIT bytes of address space, 0 for none),
:data:`EXIT_OUT_OF_MEMORY`. A signal or any other exit code means the child failed on its own.

Once the result is written, the child ends with :func:`os._exit`: tearing down ezc3d's objects
(several per sample) and the interpreter took another 0.06-0.14 s on a 5-minute, 11-marker,
120 Hz file, for nothing. (Of the child's 0.28 s there, 0.07 s are its start and the imports of
numpy and ezc3d, the rest ``ezc3d.c3d`` itself.)
"""

from __future__ import annotations

import os
import sys

EXIT_OK = 0
EXIT_REJECTED = 3
EXIT_OUT_OF_MEMORY = 4
#: The arrays the child leaves in OUT, each as ``OUT/<name>.npy`` (plain .npy, no zip).
ARRAYS = ("points", "residuals", "labels", "units", "rate", "kinds")
ERROR = "error.txt"
#: The POINT parameters that list the labels of points of one kind (C3D User Guide, POINT group;
#: Vicon Nexus, pyCGM2 and btk write them).
KIND_PARAMETERS = (
    "ANGLES",
    "FORCES",
    "MOMENTS",
    "POWERS",
    "SCALARS",
    "REACTIONS",
    "MODELED_MARKERS",
)


def limit_memory(limit: int) -> None:
    """Cap this process's address space at `limit` bytes (POSIX only; best effort)."""
    if limit <= 0:
        return
    try:
        import resource
    except ImportError:  # Windows: no rlimits; the parent's time limit still applies
        return
    try:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    except (ValueError, OSError):  # a hard limit already lower, or not permitted
        pass


def parse(path: str, out: str) -> int:
    """Parse `path` with ezc3d and save its raw point data under `out`; return the exit code."""
    import ezc3d
    import numpy as np

    try:
        c3d = ezc3d.c3d(path)
        point = c3d["parameters"]["POINT"]
        labels = list(point["LABELS"]["value"]) if "LABELS" in point else []
        k = 2
        while f"LABELS{k}" in point:
            labels.extend(point[f"LABELS{k}"]["value"])
            k += 1
        units = point["UNITS"]["value"] if "UNITS" in point else []
        rate = point["RATE"]["value"] if "RATE" in point else []
        kinds = [
            (name, str(label))
            for name in KIND_PARAMETERS
            if name in point
            for label in point[name]["value"]
            if isinstance(label, str)
        ]
        points = c3d["data"]["points"][:3]
        residuals = c3d["data"]["meta_points"]["residuals"][0]
    except MemoryError:
        return EXIT_OUT_OF_MEMORY
    except Exception as exc:  # noqa: BLE001 - every ezc3d failure, reported to the parent
        if "bad_alloc" in str(exc):  # SWIG turns C++ std::bad_alloc into RuntimeError
            return EXIT_OUT_OF_MEMORY
        with open(os.path.join(out, ERROR), "w", encoding="utf-8") as file:
            file.write(f"{type(exc).__name__}: {exc}")
        return EXIT_REJECTED
    arrays = {  # ezc3d holds samples as float32: sending them so loses nothing, halves the copy
        "points": np.asarray(points, dtype=np.float32),
        "residuals": np.asarray(residuals, dtype=np.float32),
        "labels": np.array([str(s) for s in labels], dtype=str),
        "units": np.array([str(s) for s in units], dtype=str),
        "rate": np.asarray(rate, dtype=np.float64).ravel(),
        "kinds": np.array(kinds, dtype=str).reshape(len(kinds), 2),
    }
    for name in ARRAYS:  # np.save writes the array's memory as it is: no zip, no extra copy
        np.save(os.path.join(out, f"{name}.npy"), arrays[name], allow_pickle=False)
    return EXIT_OK


def main(argv: list[str]) -> int:
    path, out, limit = argv[1], argv[2], int(argv[3])
    limit_memory(limit)
    return parse(path, out)


if __name__ == "__main__":
    code = main(sys.argv)
    # Every file is written and closed: skip freeing ezc3d's objects and the interpreter's.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
